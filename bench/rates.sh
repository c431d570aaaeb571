# Helpers shared by the DEM benchmarks (sourced by run_dem_bench.sh and run_poly_bench.sh).

# The rate shearband dem printed in its log FILE (particle-steps/s).
rate_of() { sed -n 's/.* \([0-9.e+-]*\) particle-steps\/s.*/\1/p' "$1" | tail -1; }
# The particle-steps/s of LAMMPS' log FILE.
lmp_rate_of() { awk '/^Loop time of/ {printf "%.4g\n", $12 * $9 / $4}' "$1"; }
# The largest of the rates given as arguments.
best_of() { printf '%s\n' "$@" | sort -g | tail -1; }
# The ratios of the rounds' runs, "NUM1 NUM2 ..." over "DEN1 DEN2 ...": median (lowest-highest).
per_round() {
  paste <(tr ' ' '\n' <<<"$1") <(tr ' ' '\n' <<<"$2") | awk '{print $1 / $2}' | sort -g |
    awk '{v[NR] = $1} END {m = NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2; printf "%.2f (%.2f-%.2f)", m, v[1], v[NR]}'
}

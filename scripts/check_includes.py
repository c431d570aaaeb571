#!/usr/bin/python3
"""The direction of the includes between the source folders (a CI check).

  /usr/bin/python3 scripts/check_includes.py [ROOT]
  /usr/bin/python3 scripts/check_includes.py --self-test

Each folder may include its own headers and those of the folders listed for it in
ALLOWED, never one above it: a cycle (dem/ including interop/, which includes dem/) is
an error. deal.II headers stay out of every folder but continuum/, because one deal.II translation unit takes 20-45 s and
up to 1.8 GB to compile. Prints every violation as FILE:LINE and exits 1 if there is one.
"""
import os
import re
import sys

# folder -> the folders it may include (besides itself). The pipeline's order: common at
# the bottom; dem; averaging above it (fed by the DEM's runs through dem::RunObserver,
# and by snapshots); interop beside dem and averaging (other engines' files in and
# out); calibration; continuum (it solves the calibrated laws); flowfit (calibration
# on the flow, through the continuum); compare (the stages' files against each other, the
# report); app (the command line, the pipeline).
ALLOWED = {
    "common": set(),
    "dem": {"common"},
    "averaging": {"common", "dem"},
    "interop": {"common", "dem", "averaging"},
    "calibration": {"common"},
    "continuum": {"common", "calibration"},
    "flowfit": {"common", "calibration", "continuum"},
    "compare": {"common", "calibration"},
    "app": {"common", "dem", "averaging", "interop", "calibration", "continuum", "flowfit", "compare"},
}
DEAL_II_ALLOWED = {"continuum"}
LOCAL = re.compile(r'^\s*#\s*include\s+"([^"/]+)/[^"]+"')
DEAL_II = re.compile(r'^\s*#\s*include\s+<deal\.II/')


def violations(root):
    found = []
    for folder, allowed in ALLOWED.items():
        for dirpath, _, files in os.walk(os.path.join(root, folder)):
            for name in sorted(files):
                if not name.endswith((".h", ".cc")):
                    continue
                path = os.path.join(dirpath, name)
                rel = os.path.relpath(path, root)
                for number, line in enumerate(open(path, encoding="utf-8", errors="replace"), 1):
                    m = LOCAL.match(line)
                    if m and m.group(1) in ALLOWED and m.group(1) != folder and m.group(1) not in allowed:
                        found.append(f"{rel}:{number}: {folder}/ includes {m.group(1)}/ "
                                     f"(allowed: {', '.join(sorted(allowed)) or 'none'})")
                    if DEAL_II.match(line) and folder not in DEAL_II_ALLOWED:
                        found.append(f"{rel}:{number}: a deal.II header outside continuum/")
    return found


def self_test():
    """The check finds a cycle and a stray deal.II header in a small tree, and passes a clean one."""
    import tempfile
    with tempfile.TemporaryDirectory() as root:
        def write(rel, text):
            os.makedirs(os.path.dirname(os.path.join(root, rel)), exist_ok=True)
            open(os.path.join(root, rel), "w").write(text)
        write("dem/a.cc", '#include "dem/a.h"\n#include "common/errors.h"\n')
        write("interop/b.cc", '#include "dem/a.h"\n')
        assert violations(root) == [], violations(root)
        write("dem/c.cc", '#include "interop/b.h"\n')
        write("calibration/d.cc", "#include <deal.II/base/tensor.h>\n")
        write("dem/e.cc", '#include "averaging/averaging.h"\n')  # the engine feeds the averaging, never the reverse
        found = violations(root)
        assert sorted(v.split(":")[0] for v in found) == ["calibration/d.cc", "dem/c.cc", "dem/e.cc"], found
    print("check_includes: self-test passed")


def main():
    if sys.argv[1:] == ["--self-test"]:
        self_test()
        return
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")
    found = violations(root)
    for v in found:
        print(v)
    print(f"check_includes: {len(found)} violation(s) in {', '.join(ALLOWED)}")
    sys.exit(1 if found else 0)


if __name__ == "__main__":
    main()

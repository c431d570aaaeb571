// clang-format 14 misindents this file from its first `#pragma omp` on (every
// brace after it drifts), so it keeps its hand layout until the engine is split
// into rooms.
// clang-format off
#include "dem/system.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include "common/contact_law.h"

namespace shearband::dem {

namespace {

// Uniform cells of edge >= the largest interaction range, over a box that holds
// the real particles plus one margin; positions outside are clamped to the edge
// cells (only ghosts that can touch no real particle end up there). The cell index
// runs fastest along axes[0] and slowest along axes[2]: sorted particles, and so the
// threads' blocks of rows, are layered along axes[2].
struct CellGrid {
  double origin[3] = {0, 0, 0}, inv_size = 1;
  int axes[3] = {0, 1, 2};
  int n[3] = {1, 1, 1};  // cells along axes[0], axes[1], axes[2]

  CellGrid(const Particles& p, double cell_size, double margin, const std::array<int, 3>& order) {
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (std::size_t i = 0; i < p.n_real; ++i) {
      lo[0] = std::min(lo[0], p.x[i]); hi[0] = std::max(hi[0], p.x[i]);
      lo[1] = std::min(lo[1], p.y[i]); hi[1] = std::max(hi[1], p.y[i]);
      lo[2] = std::min(lo[2], p.z[i]); hi[2] = std::max(hi[2], p.z[i]);
    }
    inv_size = 1.0 / cell_size;
    for (int a = 0; a < 3; ++a) {
      axes[a] = order[a];
      const int c = order[a];
      origin[a] = lo[c] - margin;
      n[a] = std::max(1, int((hi[c] + margin - origin[a]) * inv_size) + 1);
    }
  }
  int coord(double v, int a) const {
    return std::clamp(int((v - origin[a]) * inv_size), 0, n[a] - 1);
  }
  int cell_of(double x, double y, double z) const {
    const double r[3] = {x, y, z};
    return (coord(r[axes[2]], 2) * n[1] + coord(r[axes[1]], 1)) * n[0] + coord(r[axes[0]], 0);
  }
  int count() const { return n[0] * n[1] * n[2]; }
};

// Counting sort of indices [0, n) by cell: start[c]..start[c+1] lists cell c.
void bin(const CellGrid& grid, const Particles& p, std::size_t n, std::vector<int>& cell,
         std::vector<std::uint32_t>& start, std::vector<std::uint32_t>& order) {
  cell.resize(n);
  start.assign(grid.count() + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    cell[i] = grid.cell_of(p.x[i], p.y[i], p.z[i]);
    ++start[cell[i] + 1];
  }
  std::partial_sum(start.begin(), start.end(), start.begin());
  order.resize(n);
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
  for (std::size_t i = 0; i < n; ++i) order[fill[cell[i]]++] = std::uint32_t(i);
}

template <class T>
void permute(std::vector<T>& v, const std::vector<std::uint32_t>& order, std::size_t n,
             std::size_t stride = 1) {
  if (v.empty()) return;
  std::vector<T> tmp(v.begin(), v.begin() + n * stride);
  for (std::size_t k = 0; k < n; ++k)
    for (std::size_t s = 0; s < stride; ++s) v[k * stride + s] = tmp[order[k] * stride + s];
}

}  // namespace

void Particles::resize_total(std::size_t total) {
  n_total = total;
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &fx, &fy, &fz, &radius, &inv_mass, &inv_inertia})
    v->resize(total, 0.0);
  if (rotations)
    for (auto* v : {&wx, &wy, &wz, &tx, &ty, &tz}) v->resize(total, 0.0);
  id.resize(total, -1);
  motion.resize(total, Motion::mobile);
}

void Particles::allocate_springs() {
  if (!rotations) return;
  spring_partner.assign(n_mobile * spring_slots, -1);
  spring_x.assign(n_mobile * spring_slots, 0.0);
  spring_y.assign(n_mobile * spring_slots, 0.0);
  spring_z.assign(n_mobile * spring_slots, 0.0);
}

System::System(const Scene& scene, const Geometry& geo) : geometry(geo) {
  const auto& c = scene.contact;
  contact.kn = c.normal_stiffness;
  contact.gamma_n = c.normal_damping;
  contact.friction = c.friction;
  contact.kt = c.tangential_stiffness > 0 ? c.tangential_stiffness : 2.0 / 7.0 * c.normal_stiffness;
  contact.gamma_t = c.tangential_damping;
  particles.rotations = contact.friction > 0;
  dt = scene_time_step(scene);
  gravity = scene.dem.gravity;
  radius_max = scene.particles.radius_max;
  skin = scene_skin(scene);
  threads = std::max(1, scene.dem.threads);
  sort_interval = std::max(1, scene.dem.sort_interval);
  adaptive_balance = scene.dem.load_balance == LoadBalance::adaptive;
  overlap_limit = scene.dem.overlap_limit;

  if (geometry.ring()) {
    // Rows sorted in layers along x, which in a sector from phi = 0 is nearly the
    // radius: two threads' blocks meet on a plane x = const of area H x (sector
    // width there), about half the sector's floor area that layers along z share.
    // Fewer particles read by both threads means fewer cache lines moved between
    // the cores each step.
    cell_axes_ = {1, 2, 0};
    const double phi = geometry.sector;
    images = {{std::cos(phi), std::sin(phi), 0, 0}, {std::cos(phi), -std::sin(phi), 0, 0}};
  } else {
    images.resize(9);
    for (int sx = -1; sx <= 1; ++sx)
      for (int sy = -1; sy <= 1; ++sy) images[(sx + 1) * 3 + (sy + 1)] = {1, 0, sx * geometry.lx, sy * geometry.ly};
  }
}

void System::start_shearing() {
  shearing = true;
  step = 0;
}

void System::refresh_glue_cache() {
  const auto& p = particles;
  glue_x0_.resize(p.glue_r.size());
  glue_y0_.resize(p.glue_r.size());
  for (std::size_t g = 0; g < p.glue_r.size(); ++g) {
    glue_x0_[g] = p.glue_r[g] * std::cos(p.glue_phi[g]);
    glue_y0_[g] = p.glue_r[g] * std::sin(p.glue_phi[g]);
  }
  // The rotating glued particles as runs of consecutive indices (one per wall, as
  // they were placed), and the farthest from the axis: the walls turn rigidly, so it
  // is the one that has moved most since a list build.
  glue_runs_.clear();
  glue_farthest_ = 0;
  double r_far = -1;
  for (std::size_t k = p.n_mobile; k < p.n_real; ++k) {
    if (p.motion[k] != Motion::wall_rotating) continue;
    if (glue_runs_.empty() || glue_runs_.back().second != k) glue_runs_.push_back({k, k});
    ++glue_runs_.back().second;
    if (p.glue_r[k - p.n_mobile] > r_far) { r_far = p.glue_r[k - p.n_mobile]; glue_farthest_ = k; }
  }
}

void System::set_glued_kinematics() {
  // Before the drive starts every glued particle stays where it was placed.
  if (!shearing) return;
  auto& p = particles;
  const double omega = geometry.omega;
  const double c = std::cos(omega * time()), s = std::sin(omega * time());
  double* __restrict x = p.x.data();
  double* __restrict y = p.y.data();
  double* __restrict vx = p.vx.data();
  double* __restrict vy = p.vy.data();
  const double* __restrict x0 = glue_x0_.data() - p.n_mobile;  // indexed by k
  const double* __restrict y0 = glue_y0_.data() - p.n_mobile;
  for (const auto& [begin, end] : glue_runs_) {
    for (std::size_t k = begin; k < end; ++k) {
      const double xk = c * x0[k] - s * y0[k], yk = s * x0[k] + c * y0[k];
      x[k] = xk; y[k] = yk;
      vx[k] = -omega * yk; vy[k] = omega * xk;
    }
    if (p.rotations) std::fill(p.wz.begin() + begin, p.wz.begin() + end, omega);
  }
}

bool System::glued_moved_far() const {
  if (!shearing || glue_runs_.empty()) return false;
  const auto& p = particles;
  const std::size_t k = glue_farthest_;
  const double dx = p.x[k] - list.x_built[k], dy = p.y[k] - list.y_built[k];
  return !(dx * dx + dy * dy <= 0.25 * skin * skin);
}

void System::rotate_particle(std::size_t i, const ImageTransform& t) {
  auto& p = particles;
  t.apply_point(p.x[i], p.y[i]);
  t.apply_vector(p.vx[i], p.vy[i]);
  t.apply_vector(p.fx[i], p.fy[i]);
  if (p.rotations) {
    t.apply_vector(p.wx[i], p.wy[i]);
    t.apply_vector(p.tx[i], p.ty[i]);
    if (i < p.n_mobile)
      for (int s = 0; s < Particles::spring_slots; ++s)
        t.apply_vector(p.spring_x[i * Particles::spring_slots + s], p.spring_y[i * Particles::spring_slots + s]);
  }
}

void System::wrap_periodic() {
  auto& p = particles;
  if (geometry.ring()) {
    if (!geometry.periodic_sector) return;
    const double sector = geometry.sector;
    for (std::size_t i = 0; i < p.n_mobile; ++i) {
      double phi = std::atan2(p.y[i], p.x[i]);
      if (phi < 0) phi += 2 * pi;
      if (phi < sector) continue;
      // Left through phi = Phi (rotate back by -Phi) or through phi = 0 (by +Phi).
      rotate_particle(i, (phi - sector) < (2 * pi - phi) ? images[1] : images[0]);
    }
    const double omega_t = (shearing ? geometry.omega : 0.0) * time();
    bool wrapped = false;
    for (std::size_t k = p.n_mobile; k < p.n_real; ++k) {
      if (p.motion[k] != Motion::wall_rotating) continue;
      double& phi0 = p.glue_phi[k - p.n_mobile];
      while (phi0 + omega_t >= sector) { phi0 -= sector; wrapped = true; }
    }
    if (wrapped) {
      refresh_glue_cache();
      set_glued_kinematics();
    }
  } else {
    for (std::size_t i = 0; i < p.n_mobile; ++i) {
      p.x[i] -= geometry.lx * std::floor(p.x[i] / geometry.lx);
      p.y[i] -= geometry.ly * std::floor(p.y[i] / geometry.ly);
    }
  }
}

void System::sort_by_cell() {
  auto& p = particles;
  const double cutoff = 2 * radius_max + skin;
  CellGrid grid(p, cutoff, cutoff, cell_axes_);
  std::vector<int> cell;
  std::vector<std::uint32_t> start, order;
  bin(grid, p, p.n_mobile, cell, start, order);
  const std::size_t n = p.n_mobile;
  for (auto* v : {&p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz, &p.fx, &p.fy, &p.fz, &p.radius,
                  &p.inv_mass, &p.inv_inertia})
    permute(*v, order, n);
  if (p.rotations) {
    for (auto* v : {&p.wx, &p.wy, &p.wz, &p.tx, &p.ty, &p.tz}) permute(*v, order, n);
    permute(p.spring_partner, order, n, Particles::spring_slots);
    permute(p.spring_x, order, n, Particles::spring_slots);
    permute(p.spring_y, order, n, Particles::spring_slots);
    permute(p.spring_z, order, n, Particles::spring_slots);
  }
  permute(p.id, order, n);
  permute(p.motion, order, n);
}

void System::make_ghosts() {
  auto& p = particles;
  const double margin = 2 * radius_max + skin;
  list.ghost_source.clear();
  list.ghost_image.clear();
  auto add = [&](std::size_t src, int image) {
    list.ghost_source.push_back(std::uint32_t(src));
    list.ghost_image.push_back(std::uint8_t(image));
  };
  if (geometry.ring()) {
    if (geometry.periodic_sector)
      for (std::size_t i = 0; i < p.n_real; ++i) {
        if (geometry.distance_to_start_plane(p.x[i], p.y[i]) < margin) add(i, 0);  // image at +Phi
        if (geometry.distance_to_end_plane(p.x[i], p.y[i]) < margin) add(i, 1);    // image at -Phi
      }
  } else {
    const double lx = geometry.lx, ly = geometry.ly;
    for (std::size_t i = 0; i < p.n_real; ++i) {
      const int sx = p.x[i] < margin ? 1 : (p.x[i] > lx - margin ? -1 : 0);
      const int sy = p.y[i] < margin ? 1 : (p.y[i] > ly - margin ? -1 : 0);
      if (sx) add(i, (sx + 1) * 3 + 1);
      if (sy) add(i, 1 * 3 + (sy + 1));
      if (sx && sy) add(i, (sx + 1) * 3 + (sy + 1));
    }
  }
  attach_ghost_metadata();
}

void System::attach_ghost_metadata() {
  auto& p = particles;
  p.resize_total(p.n_real + list.ghost_source.size());
  for (std::size_t g = 0; g < list.ghost_source.size(); ++g) {
    const std::size_t k = p.n_real + g, src = list.ghost_source[g];
    p.radius[k] = p.radius[src];
    p.inv_mass[k] = p.inv_mass[src];
    p.inv_inertia[k] = p.inv_inertia[src];
    p.id[k] = p.id[src];
    p.motion[k] = p.motion[src];
  }
}

void System::refresh_ghosts() { refresh_ghosts(0, list.ghost_source.size()); }

void System::refresh_ghosts(std::size_t begin, std::size_t end) {
  auto& p = particles;
  for (std::size_t g = begin; g < end; ++g) {
    const std::size_t k = p.n_real + g, src = list.ghost_source[g];
    const ImageTransform& t = images[list.ghost_image[g]];
    p.x[k] = p.x[src]; p.y[k] = p.y[src]; p.z[k] = p.z[src];
    t.apply_point(p.x[k], p.y[k]);
    p.vx[k] = p.vx[src]; p.vy[k] = p.vy[src]; p.vz[k] = p.vz[src];
    t.apply_vector(p.vx[k], p.vy[k]);
    if (p.rotations) {
      p.wx[k] = p.wx[src]; p.wy[k] = p.wy[src]; p.wz[k] = p.wz[src];
      t.apply_vector(p.wx[k], p.wy[k]);
    }
  }
}

// Every thread of the team calls this: the serial set-up and the final
// concatenation run on thread 0, the pair search is split over the threads by rows.
// The list is the same for any thread count: rows hold their partners sorted.
void System::rebuild_list(int thread, TeamBarrier& team) {
  if (thread == 0) prepare_list_build();
  team.wait();
  search_rows(thread, team.size());
  team.wait();
  if (thread == 0) place_rows();
  team.wait();
  copy_rows(thread);  // and their balance costs and reference positions
  team.wait();
  if (thread == 0) finish_list_build();
  team.wait();
}

void System::rebuild_list() {
  TeamBarrier solo(1);
  rebuild_list(0, solo);
}

void System::prepare_list_build() {
  auto& p = particles;
  wrap_periodic();
  if (list.builds == 0 || list.steps_since_sort >= sort_interval) {
    sort_by_cell();
    list.steps_since_sort = 0;
  }
  make_ghosts();
  refresh_ghosts();
  const double cutoff = 2 * radius_max + skin;
  const CellGrid grid(p, cutoff, cutoff, cell_axes_);
  search_.nx = grid.n[0]; search_.ny = grid.n[1]; search_.nz = grid.n[2];
  bin(grid, p, p.n_total, search_.cell, search_.start, search_.order);
  search_.rows.resize(std::max<std::size_t>(search_.rows.size(), std::size_t(std::max(1, threads))));
  rank_pairs();
}

// Which row takes a pair: the one of the particle with the smaller key. Glued
// particles have no row, so they rank after every mobile one; a ghost image ranks as
// its source (a particle's own image has its key: never a pair). Frictionless, the
// key is (thread, id) under the last row split: a pair across two threads' blocks
// goes to the lower thread's row, so a thread reads only the particles of the
// threads after it and only those are read by another thread (classify_rows: late).
// With the id alone, about every particle near a block boundary was read across it
// in both directions, and each of those is cache lines moved between the cores every
// step. With friction the key is the id alone: the tangential springs live in the
// row of the pair, and a pair must not move to another row when the split moves.
// Depends on the positions at the builds only: the same list in every run of a
// thread count.
void System::rank_pairs() {
  const auto& p = particles;
  const int team = std::max(1, threads);
  auto& key = search_.key;
  key.resize(p.n_total);
  constexpr int id_bits = 48;
  for (int t = 0; t < team; ++t) {
    const std::int64_t owner = p.rotations ? 0 : t;
    for (std::size_t i = search_row(t, team); i < search_row(t + 1, team); ++i) key[i] = (owner << id_bits) + p.id[i];
  }
  const std::int64_t glued = std::int64_t(team) << id_bits;
  for (std::size_t k = p.n_mobile; k < p.n_real; ++k) key[k] = glued + p.id[k];
  for (std::size_t g = 0; g < list.ghost_source.size(); ++g) key[p.n_real + g] = key[list.ghost_source[g]];
}

// Thread t's first row in a list build of a team of `team` threads: that of the last
// row split (balance_rows: about equal work, at each thread's speed under adaptive
// balance) if it was made for this team, else equal counts. The list does not depend
// on the team of the search (rank_pairs uses the split of `threads`).
std::size_t System::search_row(int t, int team) const {
  const std::size_t n = particles.n_mobile;
  const bool split_known = row_split_.size() == std::size_t(team) + 1 && row_split_[team] == n;
  return split_known ? row_split_[t] : n * t / team;
}

void System::search_rows(int thread, int team) {
  auto& p = particles;
  const std::size_t begin = search_row(thread, team), end = search_row(thread + 1, team);
  auto& out = search_.rows[thread];
  out.first = begin;
  out.count.assign(end - begin, 0);
  out.partner.clear();
  const int nx = search_.nx, ny = search_.ny, nz = search_.nz;
  const int* cell = search_.cell.data();
  const std::uint32_t* start = search_.start.data();
  const std::uint32_t* order = search_.order.data();
  const double *X = p.x.data(), *Y = p.y.data(), *Z = p.z.data(), *A = p.radius.data();
  const std::int64_t* key = search_.key.data();
  for (std::size_t i = begin; i < end; ++i) {
    const std::size_t row_begin = out.partner.size();
    const int ci = cell[i];
    const int cx = ci % nx, cy = (ci / nx) % ny, cz = ci / (nx * ny);
    const double xi = X[i], yi = Y[i], zi = Z[i], reach = A[i] + skin;
    const std::int64_t key_i = key[i];
    for (int z = std::max(0, cz - 1); z <= std::min(nz - 1, cz + 1); ++z)
      for (int y = std::max(0, cy - 1); y <= std::min(ny - 1, cy + 1); ++y) {
        // The three cells along the grid's fastest axis are contiguous in `order`.
        const int row = (z * ny + y) * nx;
        const std::uint32_t s0 = start[row + std::max(0, cx - 1)], s1 = start[row + std::min(nx - 1, cx + 1) + 1];
        for (std::uint32_t s = s0; s < s1; ++s) {
          const std::uint32_t j = order[s];
          if (key[j] <= key_i) continue;  // each pair once, in the smaller key's row (rank_pairs; j = i too)
          const double rx = xi - X[j], ry = yi - Y[j], rz = zi - Z[j];
          const double range = reach + A[j];
          if (rx * rx + ry * ry + rz * rz < range * range) out.partner.push_back(j);
        }
      }
    // Sorted partners: the force sum order does not depend on the cell layout.
    std::sort(out.partner.begin() + row_begin, out.partner.end());
    out.count[i - begin] = std::uint32_t(out.partner.size() - row_begin);
  }
}

// Where each thread's rows of the search go in the list (offsets in row order).
void System::place_rows() {
  auto& p = particles;
  list.row_start.resize(p.n_mobile + 1);
  std::size_t total = 0;
  for (auto& r : search_.rows) {
    r.offset = total;
    total += r.partner.size();
  }
  list.partner.resize(total);
  list.row_start[p.n_mobile] = std::uint32_t(total);
  row_cost_.resize(p.n_mobile);
  list.x_built.resize(p.n_real);
  list.y_built.resize(p.n_real);
  list.z_built.resize(p.n_real);
}

// Thread `thread`'s rows of the search: partners into the list, row starts, the rows'
// balance costs and the reference positions of the skin criterion.
void System::copy_rows(int thread) {
  auto& p = particles;
  auto& r = search_.rows[thread];
  std::copy(r.partner.begin(), r.partner.end(), list.partner.begin() + r.offset);
  // Row ends from the counts: the next thread writes the row start after our last row.
  std::size_t k = r.offset;
  for (std::size_t q = 0; q < r.count.size(); ++q) {
    const std::size_t i = r.first + q;
    list.row_start[i] = std::uint32_t(k);
    row_cost_[i] = row_work(i, std::uint32_t(k), std::uint32_t(k + r.count[q]), p.x.data(), p.y.data(), p.z.data());
    k += r.count[q];
  }
  const std::size_t begin = r.first, end = r.first + r.count.size();
  r.count.clear();
  r.partner.clear();
  std::copy(p.x.begin() + begin, p.x.begin() + end, list.x_built.begin() + begin);
  std::copy(p.y.begin() + begin, p.y.begin() + end, list.y_built.begin() + begin);
  std::copy(p.z.begin() + begin, p.z.begin() + end, list.z_built.begin() + begin);
}

void System::finish_list_build() {
  auto& p = particles;
  balance_rows();
  // The glued particles' reference positions (the mobile ones: copy_rows).
  std::copy(p.x.begin() + p.n_mobile, p.x.begin() + p.n_real, list.x_built.begin() + p.n_mobile);
  std::copy(p.y.begin() + p.n_mobile, p.y.begin() + p.n_real, list.y_built.begin() + p.n_mobile);
  std::copy(p.z.begin() + p.n_mobile, p.z.begin() + p.n_real, list.z_built.begin() + p.n_mobile);
  ++list.builds;
  prepare_force_buffers();
}

// Row i's work in a step, its entries being [k_begin, k_end), in units of a pair
// within the skin (1): a pair in contact costs 4 more (the force), a row 2
// (integration and the wall checks).
double System::row_work(std::size_t i, std::uint32_t k_begin, std::uint32_t k_end, const double* x, const double* y,
                        const double* z) const {
  constexpr double pair_cost = 1, contact_cost = 4, row_cost = 2;
  const auto& p = particles;
  double c = row_cost;
  for (std::uint32_t k = k_begin; k < k_end; ++k) {
    const std::uint32_t j = list.partner[k];
    const double rx = x[i] - x[j], ry = y[i] - y[j], rz = z[i] - z[j], sum = p.radius[i] + p.radius[j];
    c += pair_cost + (rx * rx + ry * ry + rz * rz < sum * sum ? contact_cost : 0);
  }
  return c;
}

std::vector<double> adapt_shares(const std::vector<double>& shares, const std::vector<double>& cost,
                                 const std::vector<double>& busy) {
  const std::size_t n = shares.size();
  if (cost.size() != n || busy.size() != n || n == 0) return shares;
  std::vector<double> speed(n);
  double sum = 0;
  for (std::size_t t = 0; t < n; ++t) {
    if (!(busy[t] > 0 && cost[t] > 0)) return shares;  // nothing measured yet
    speed[t] = cost[t] / busy[t];
    sum += speed[t];
  }
  std::vector<double> out(n);
  for (std::size_t t = 0; t < n; ++t) out[t] = 0.5 * shares[t] + 0.5 * speed[t] / sum;
  return out;
}

void System::balance_rows() {
  // Rows per thread of about equal work in a step (row_work), plus each ghost
  // image 1 (its refresh, by the thread owning its source). The last thread also
  // moves the rotating glued particles and refreshes the glued particles' images, 5
  // per rotating glued particle. Both meetings of a step are split (advance: interior
  // rows ahead, early rows integrated before the wait), so the sum of integration and
  // forces per thread is what must be equal; the weights come from per-thread timings
  // (bench/notes/2026-12-17-dem-threads.md): counting pairs alone leaves the thread with
  // the bottom of the packing, denser and more compressed, more work.
  // Depends only on the positions at the build: the same split in every run.
  constexpr double ghost_cost = 1, glue_cost = 5;
  const auto& p = particles;
  const std::size_t n = p.n_mobile;
  std::vector<double> cost(n + 1, 0.0);  // cost[i + 1]: row i's own, then the prefix sums
  std::copy(row_cost_.begin(), row_cost_.begin() + n, cost.begin() + 1);
  double last_thread_extra = 0;
  for (const std::uint32_t src : list.ghost_source) (src < n ? cost[src + 1] : last_thread_extra) += ghost_cost;
  for (const auto& [begin, end] : glue_runs_) last_thread_extra += glue_cost * double(end - begin);
  std::partial_sum(cost.begin(), cost.end(), cost.begin());
  const double total = cost[n] + last_thread_extra;
  // Fixed: equal shares. Adaptive: shares that follow the threads' speed (adapt_shares).
  share_.resize(threads, 1.0 / threads);
  if (adaptive_balance && threads > 1 && thread_cost_.size() == std::size_t(threads) &&
      timing.threads.size() >= std::size_t(threads)) {
    std::vector<double> busy(threads);
    for (int t = 0; t < threads; ++t) busy[t] = timing.threads[t].busy_since_balance;
    share_ = adapt_shares(share_, thread_cost_, busy);
  } else {
    std::fill(share_.begin(), share_.end(), 1.0 / threads);
  }
  for (auto& pt : timing.threads) pt.busy_since_balance = 0;
  row_split_.assign(threads + 1, n);
  row_split_[0] = 0;
  std::size_t i = 0;
  double before = 0;  // the shares of threads before t
  for (int t = 1; t < threads; ++t) {
    before += share_[t - 1];
    const double target = adaptive_balance ? total * before : total * t / threads;
    while (i < n && cost[i] < target) ++i;
    row_split_[t] = i;
  }
  thread_cost_.resize(threads);
  for (int t = 0; t < threads; ++t) thread_cost_[t] = cost[row_split_[t + 1]] - cost[row_split_[t]];
  thread_cost_[threads - 1] += last_thread_extra;
  // Ghosts are listed in the order of their sources (make_ghosts scans the real
  // particles in order): each thread refreshes the images of its own rows, whose
  // positions it has just written. Images of glued particles go to the last thread.
  ghost_split_.assign(threads + 1, list.ghost_source.size());
  ghost_split_[0] = 0;
  for (int t = 1; t < threads; ++t)
    ghost_split_[t] = std::size_t(std::lower_bound(list.ghost_source.begin(), list.ghost_source.end(),
                                                   std::uint32_t(row_split_[t])) - list.ghost_source.begin());
  ++split_version_;
}

void System::attach_restored_list() {
  measure_radius_max();
  refresh_glue_cache();  // balance_rows counts the rotating glued particles
  // The rows' costs as the build counted them, at the positions of the build (ghost
  // images as refresh_ghosts placed them): the row split of the run that wrote the
  // checkpoint, and so the same force sums and the same next list.
  auto& p = particles;
  attach_ghost_metadata();
  std::vector<double> x(list.x_built), y(list.y_built), z(list.z_built);
  x.resize(p.n_total); y.resize(p.n_total); z.resize(p.n_total);
  for (std::size_t g = 0; g < list.ghost_source.size(); ++g) {
    const std::size_t k = p.n_real + g, src = list.ghost_source[g];
    x[k] = x[src]; y[k] = y[src]; z[k] = z[src];
    images[list.ghost_image[g]].apply_point(x[k], y[k]);
  }
  row_cost_.resize(p.n_mobile);
  for (std::size_t i = 0; i < p.n_mobile; ++i)
    row_cost_[i] = row_work(i, list.row_start[i], list.row_start[i + 1], x.data(), y.data(), z.data());
  balance_rows();
  set_glued_kinematics();
  refresh_ghosts();
}

void System::measure_radius_max() {
  const auto& r = particles.radius;
  radius_max = std::max(radius_max, *std::max_element(r.begin(), r.begin() + particles.n_real));
}

void System::initialise() {
  measure_radius_max();
  refresh_glue_cache();
  set_glued_kinematics();
  rebuild_list();
  refresh_ghosts();
  compute_forces();
}

template <bool Friction, bool Threaded>
void System::pair_forces(int thread, int parity, const std::vector<std::uint32_t>* rows) {
  auto& p = particles;
  const std::size_t row_begin = row_split_[thread], row_end = row_split_[thread + 1];
  const std::uint32_t* listed = rows ? rows->data() : nullptr;
  const std::size_t row_count = rows ? rows->size() : row_end - row_begin;

  double *FX = p.fx.data(), *FY = p.fy.data(), *FZ = p.fz.data();
  double *TX = Friction ? p.tx.data() : nullptr, *TY = Friction ? p.ty.data() : nullptr,
         *TZ = Friction ? p.tz.data() : nullptr;
  // Contributions to particles outside this thread's rows go to its remote buffer;
  // no thread writes another's rows.
  const std::size_t n_mobile = p.n_mobile, n_real = p.n_real;
  const std::uint32_t* ghost_source = list.ghost_source.data();
  const std::uint8_t* ghost_image = list.ghost_image.data();
  RemoteForces* remote = Threaded ? &remote_[parity * threads + thread] : nullptr;
  const std::size_t m = p.n_total;
  double *RX = nullptr, *RY = nullptr, *RZ = nullptr, *RTX = nullptr, *RTY = nullptr, *RTZ = nullptr;
  char* remote_flag = remote ? remote->flag.data() : nullptr;
  if (remote) {
    double* b = remote->f.data();
    RX = b; RY = b + m; RZ = b + 2 * m;
    if (Friction) { RTX = b + 3 * m; RTY = b + 4 * m; RTZ = b + 5 * m; }
  }
  const double* X = p.x.data(); const double* Y = p.y.data(); const double* Z = p.z.data();
  const double* VX = p.vx.data(); const double* VY = p.vy.data(); const double* VZ = p.vz.data();
  const double* A = p.radius.data();
  const std::uint32_t* partner = list.partner.data();
  const double kn = contact.kn, gn = contact.gamma_n;
  const double kt = contact.kt, gt = contact.gamma_t, mu = contact.friction, h = dt;
  const bool ring = geometry.ring();
  const double r_in = geometry.r_in, r_out = geometry.r_out;
  constexpr int S = Particles::spring_slots;
  double worst = 0;
  std::size_t worst_i = 0;
  std::int64_t worst_j = 0;

  for (std::size_t r = 0; r < row_count; ++r) {
    const std::size_t i = listed ? listed[r] : row_begin + r;
    const double xi = X[i], yi = Y[i], zi = Z[i], ai = A[i];
    const double vxi = VX[i], vyi = VY[i], vzi = VZ[i];
    double fxi = 0, fyi = 0, fzi = 0, txi = 0, tyi = 0, tzi = 0;
    double wxi = 0, wyi = 0, wzi = 0;
    bool touched[S] = {};
    if constexpr (Friction) { wxi = p.wx[i]; wyi = p.wy[i]; wzi = p.wz[i]; }

    for (std::uint32_t k = list.row_start[i]; k < list.row_start[i + 1]; ++k) {
      const std::uint32_t j = partner[k];
      const double rx = xi - X[j], ry = yi - Y[j], rz = zi - Z[j];
      const double sum = ai + A[j];
      const double d2 = rx * rx + ry * ry + rz * rz;
      if (d2 >= sum * sum) continue;
      const double d = std::sqrt(d2);
      const double inv_d = 1.0 / d;
      const double nx = rx * inv_d, ny = ry * inv_d, nz = rz * inv_d;
      const double delta = sum - d;
      double ux = vxi - VX[j], uy = vyi - VY[j], uz = vzi - VZ[j];
      if constexpr (Friction) {
        // Contact-point velocity of i relative to j: subtract (a_i w_i + a_j w_j) x n.
        const double aj = A[j];
        const double sx = ai * wxi + aj * p.wx[j], sy = ai * wyi + aj * p.wy[j],
                     sz = ai * wzi + aj * p.wz[j];
        ux -= sy * nz - sz * ny;
        uy -= sz * nx - sx * nz;
        uz -= sx * ny - sy * nx;
      }
      const double vn = ux * nx + uy * ny + uz * nz;
      double fn = kn * delta - gn * vn;
      fn = fn > 0 ? fn : 0;
      double fx = fn * nx, fy = fn * ny, fz = fn * nz;
      double tjx = 0, tjy = 0, tjz = 0;  // torque on j (friction)
      const double a_small = std::min(ai, A[j]);
      if (delta > worst * a_small) { worst = delta / a_small; worst_i = i; worst_j = p.id[j]; }  // rarely divides

      if constexpr (Friction) {
        const double vtx = ux - vn * nx, vty = uy - vn * ny, vtz = uz - vn * nz;
        const std::int64_t partner_id = p.id[j];
        int slot = -1, free_slot = -1;
        for (int s = 0; s < S; ++s) {
          const std::int64_t q = p.spring_partner[i * S + s];
          if (q == partner_id) { slot = s; break; }
          if (q < 0 && free_slot < 0) free_slot = s;
        }
        if (slot < 0) {
          if (free_slot < 0) {
            worst = INFINITY; worst_i = i; worst_j = -100;  // reported as slot overflow
            continue;
          }
          slot = free_slot;
          p.spring_partner[i * S + slot] = partner_id;
          p.spring_x[i * S + slot] = p.spring_y[i * S + slot] = p.spring_z[i * S + slot] = 0;
        }
        touched[slot] = true;
        double& ex = p.spring_x[i * S + slot];
        double& ey = p.spring_y[i * S + slot];
        double& ez = p.spring_z[i * S + slot];
        // Keep the spring in the tangent plane at its length, then stretch it.
        const double len0 = std::sqrt(ex * ex + ey * ey + ez * ez);
        const double en = ex * nx + ey * ny + ez * nz;
        ex -= en * nx; ey -= en * ny; ez -= en * nz;
        const double len1 = std::sqrt(ex * ex + ey * ey + ez * ez);
        if (len1 > 0) { const double sc = len0 / len1; ex *= sc; ey *= sc; ez *= sc; }
        ex += vtx * h; ey += vty * h; ez += vtz * h;
        double ftx = -kt * ex - gt * vtx, fty = -kt * ey - gt * vty, ftz = -kt * ez - gt * vtz;
        const double ft = std::sqrt(ftx * ftx + fty * fty + ftz * ftz);
        const double cap = mu * fn;
        if (ft > cap) {
          const double sc = ft > 0 ? cap / ft : 0;
          ftx *= sc; fty *= sc; ftz *= sc;
          ex = -(ftx + gt * vtx) / kt; ey = -(fty + gt * vty) / kt; ez = -(ftz + gt * vtz) / kt;
        }
        fx += ftx; fy += fty; fz += ftz;
        // Torque on each sphere: (-a n) x f_t.
        const double cx = ny * ftz - nz * fty, cy = nz * ftx - nx * ftz, cz = nx * fty - ny * ftx;
        txi -= ai * cx; tyi -= ai * cy; tzi -= ai * cz;
        tjx = A[j] * cx; tjy = A[j] * cy; tjz = A[j] * cz;
      }
      fxi += fx; fyi += fy; fzi += fz;
      // The reaction goes to j or, for a ghost image, to its source in the source's frame.
      // One thread: the ghost slot takes it, folded onto the source afterwards (no
      // branch here). Threads: straight onto the source, which usually lies in the
      // same thread's rows, so that no ghost slot is shared between threads.
      std::size_t jt = j;
      if (Threaded && j >= n_real) {
        const std::size_t g = j - n_real;
        jt = ghost_source[g];
        const ImageTransform& image = images[ghost_image[g]];
        image.apply_inverse_vector(fx, fy);
        if constexpr (Friction) image.apply_inverse_vector(tjx, tjy);
      }
      // Glued particles move as the walls prescribe: no force on them is needed.
      if (jt >= n_mobile && jt < n_real) continue;
      const bool direct = !Threaded || (jt >= row_begin && jt < row_end);
      if (direct) {
        FX[jt] -= fx; FY[jt] -= fy; FZ[jt] -= fz;
        if constexpr (Friction) { TX[jt] -= tjx; TY[jt] -= tjy; TZ[jt] -= tjz; }
      } else {
        if (!remote_flag[jt]) { remote_flag[jt] = 1; remote->touched.push_back(std::uint32_t(jt)); }
        RX[jt] -= fx; RY[jt] -= fy; RZ[jt] -= fz;
        if constexpr (Friction) { RTX[jt] -= tjx; RTY[jt] -= tjy; RTZ[jt] -= tjz; }
      }
    }

    // Smooth frictionless walls: bottom plane and, in ring cells, the cylinders.
    auto wall = [&](double delta, double nx, double ny, double nz, int wall_id) {
      if (delta <= 0) return;
      const double vn = vxi * nx + vyi * ny + vzi * nz;
      double fn = kn * delta - gn * vn;
      fn = fn > 0 ? fn : 0;
      fxi += fn * nx; fyi += fn * ny; fzi += fn * nz;
      if (delta > worst * ai) { worst = delta / ai; worst_i = i; worst_j = wall_id; }
    };
    wall(ai - zi, 0, 0, 1, -1);
    if (ring) {
      const double rr = std::sqrt(xi * xi + yi * yi);
      const double ex = xi / rr, ey = yi / rr;
      wall(ai - (rr - r_in), ex, ey, 0, -2);
      wall(ai - (r_out - rr), -ex, -ey, 0, -3);
    }

    FX[i] += fxi; FY[i] += fyi; FZ[i] += fzi;
    if constexpr (Friction) {
      TX[i] += txi; TY[i] += tyi; TZ[i] += tzi;
      for (int s = 0; s < S; ++s)
        if (!touched[s]) p.spring_partner[i * S + s] = -1;  // contact opened: spring gone
    }
  }

  if (worst > peak_overlap) {
#pragma omp critical(shearband_peak)
    peak_overlap = std::max(peak_overlap, worst);
  }
  if (worst > overlap_limit) {
#pragma omp critical(shearband_overlap)
    if (worst > worst_overlap_) {
      worst_overlap_ = worst;
      std::ostringstream os;
      if (worst_j == -100)
        os << "particle " << p.id[worst_i] << " has more than " << S << " frictional contacts";
      else {
        os << "overlap of " << 100 * worst << " % of the smaller radius between particle "
           << p.id[worst_i] << " and ";
        if (worst_j >= 0) os << "particle " << worst_j;
        else os << (worst_j == -1 ? "the bottom wall" : worst_j == -2 ? "the inner cylinder" : "the outer cylinder");
      }
      os << " (limit " << 100 * overlap_limit << " %; time step too large or stiffness too small for the load?)";
      overlap_message_ = os.str();
    }
  }
}

void System::zero_forces(std::size_t begin, std::size_t end) {
  auto& p = particles;
  std::vector<double>* f[6] = {&p.fx, &p.fy, &p.fz, &p.tx, &p.ty, &p.tz};
  for (int c = 0; c < (p.rotations ? 6 : 3); ++c) std::fill(f[c]->begin() + begin, f[c]->begin() + end, 0.0);
}

void System::prepare_force_buffers() {
  auto& p = particles;
  if (threads == 1) return;
  remote_.resize(2 * threads);
  const std::size_t width = p.rotations ? 6 : 3;
  for (auto& r : remote_)
    if (r.f.size() != width * p.n_total) {  // entries are zeroed after each use
      r.f.assign(width * p.n_total, 0.0);
      r.flag.assign(p.n_total, 0);
      r.touched.clear();
    }
}

void System::add_remote_forces(int thread, int parity) {
  // Thread `thread` takes from every buffer, in buffer order, what belongs to its
  // rows: the sum is the same for every run with this thread count.
  auto& p = particles;
  const std::size_t m = p.n_total, begin = row_split_[thread], end = row_split_[thread + 1];
  double* f[6] = {p.fx.data(), p.fy.data(), p.fz.data(), p.tx.data(), p.ty.data(), p.tz.data()};
  const std::size_t width = p.rotations ? 6 : 3;
  for (int u = 0; u < threads; ++u) {
    RemoteForces& r = remote_[parity * threads + u];
    for (const std::uint32_t j : r.touched) {
      if (j < begin || j >= end) continue;
      for (std::size_t c = 0; c < width; ++c) {
        f[c][j] += r.f[c * m + j];
        r.f[c * m + j] = 0;
      }
      r.flag[j] = 0;
    }
  }
}

// Which of this thread's rows read only what the thread itself writes in a step's
// integration: its rows, the ghost images it refreshes, glued particles at rest.
// Their forces can be computed before the other threads have integrated.
void System::classify_rows(int thread) {
  const auto& p = particles;
  auto& rc = row_classes_[thread];
  rc.interior.clear();
  rc.boundary.clear();
  const std::size_t begin = row_split_[thread], end = row_split_[thread + 1];
  const std::size_t g_begin = ghost_split_[thread], g_end = ghost_split_[thread + 1];
  const bool glue_mine = thread == glue_thread();
  auto mine = [&](std::size_t j) {
    if (j < p.n_mobile) return j >= begin && j < end;
    if (j < p.n_real) return glue_mine || p.motion[j] != Motion::wall_rotating;
    const std::size_t g = j - p.n_real;
    return g >= g_begin && g < g_end;
  };
  for (std::size_t i = begin; i < end; ++i) {
    bool interior = true;
    for (std::uint32_t k = list.row_start[i]; k < list.row_start[i + 1] && interior; ++k) interior = mine(list.partner[k]);
    (interior ? rc.interior : rc.boundary).push_back(std::uint32_t(i));
  }

  // Early and late rows: which of ours the other threads' rows read.
  auto& read = rc.read_by_others;
  read.assign(end - begin, 0);
  for (int u = 0; u < threads; ++u) {
    if (u == thread) continue;
    for (std::uint32_t k = list.row_start[row_split_[u]]; k < list.row_start[row_split_[u + 1]]; ++k) {
      std::size_t j = list.partner[k];
      if (j >= p.n_real) j = list.ghost_source[j - p.n_real];
      if (j >= begin && j < end) read[j - begin] = 1;
    }
  }
  // Early runs shorter than this stay late: runs are loops, and a short one costs more
  // in overhead than its integration could hide.
  constexpr std::size_t min_early_run = 16;
  rc.early_rows.clear();
  rc.late_rows.clear();
  std::size_t late_from = begin;
  for (std::size_t i = begin; i < end;) {
    std::size_t e = i;
    while (e < end && !read[e - begin]) ++e;
    if (e - i >= min_early_run) {
      if (i > late_from) rc.late_rows.push_back({late_from, i});
      rc.early_rows.push_back({i, e});
      late_from = e;
    }
    i = e + 1;
  }
  if (end > late_from) rc.late_rows.push_back({late_from, end});
  // A ghost image goes with its source: early, late, or (a glued particle at rest,
  // whose image the list build has placed) not refreshed at all. Rewriting it each
  // step, even with the same values, would take its cache lines from the threads
  // whose rows read it: the images of the floor span every thread's rows.
  for (auto& r : read) r = 1;  // now: "late"
  for (const auto& [b, e] : rc.early_rows) std::fill(read.begin() + (b - begin), read.begin() + (e - begin), 0);
  enum { early, late, at_rest };
  auto ghost_class = [&](std::size_t g) {
    const std::size_t src = list.ghost_source[g];
    if (src >= p.n_mobile) return p.motion[src] == Motion::wall_rotating ? late : at_rest;
    return src >= begin && src < end && !read[src - begin] ? early : late;
  };
  rc.early_ghosts.clear();
  rc.late_ghosts.clear();
  for (std::size_t g = g_begin; g < g_end;) {
    const int c = ghost_class(g);
    std::size_t e = g + 1;
    while (e < g_end && ghost_class(e) == c) ++e;
    if (c != at_rest) (c == early ? rc.early_ghosts : rc.late_ghosts).push_back({g, e});
    g = e;
  }
  rc.split = split_version_;
}

// Kick-drift of these rows, refresh of these ghost images, the rows' forces to zero;
// true if a particle moved beyond half the skin.
bool System::integrate_runs(const Runs& rows, const Runs& ghosts, bool pending) {
  bool far = false;
  for (const auto& [b, e] : rows) far |= kick_drift(b, e, pending);
  for (const auto& [b, e] : ghosts) refresh_ghosts(b, e);
  for (const auto& [b, e] : rows) zero_forces(b, e);
  return far;
}

void System::pair_pass(int thread, int parity, const std::vector<std::uint32_t>& rows) {
  if (rows.empty()) return;
  particles.rotations ? pair_forces<true, true>(thread, parity, &rows) : pair_forces<false, true>(thread, parity, &rows);
}

// Undo a pass computed ahead with a list that the step then rebuilt: this thread's
// forces and its remote buffer back to zero. Frictionless only (springs are not undone).
void System::discard_pair_pass(int thread, int parity) {
  auto& p = particles;
  zero_forces(row_split_[thread], row_split_[thread + 1]);
  RemoteForces& r = remote_[parity * threads + thread];
  const std::size_t m = p.n_total, width = p.rotations ? 6 : 3;
  for (const std::uint32_t j : r.touched) {
    for (std::size_t c = 0; c < width; ++c) r.f[c * m + j] = 0;
    r.flag[j] = 0;
  }
  r.touched.clear();
}

void System::fold_ghost_forces() {
  // One thread: forces on ghost images belong to their source, in its frame.
  auto& p = particles;
  for (std::size_t g = 0; g < list.ghost_source.size(); ++g) {
    const std::size_t k = p.n_real + g, src = list.ghost_source[g];
    if (src >= p.n_mobile) continue;  // glued: no force needed
    const ImageTransform& t = images[list.ghost_image[g]];
    double fx = p.fx[k], fy = p.fy[k];
    t.apply_inverse_vector(fx, fy);
    p.fx[src] += fx; p.fy[src] += fy; p.fz[src] += p.fz[k];
    if (p.rotations) {
      double tx = p.tx[k], ty = p.ty[k];
      t.apply_inverse_vector(tx, ty);
      p.tx[src] += tx; p.ty[src] += ty; p.tz[src] += p.tz[k];
    }
  }
}

// Forces at the current state (the start of a run); advance() does the same inline.
void System::compute_forces() {
  auto& p = particles;
  zero_forces(0, p.n_total);
  const int saved = threads;
  const auto saved_split = row_split_;
  threads = 1;  // once per run: no need for the buffers
  row_split_ = {0, p.n_mobile};
  p.rotations ? pair_forces<true, false>(0) : pair_forces<false, false>(0);
  fold_ghost_forces();
  threads = saved;
  row_split_ = saved_split;
}

// The settling cap on a particle's speed (no-op when speed_limit = 0).
inline void cap_speed(double limit, double& vx, double& vy, double& vz) {
  if (limit <= 0) return;
  const double v2 = vx * vx + vy * vy + vz * vz;
  if (v2 > limit * limit) {
    const double scale = limit / std::sqrt(v2);
    vx *= scale; vy *= scale; vz *= scale;
  }
}

// Second half kick of velocity Verlet for particles [b, e), with the settling cap.
void System::kick(std::size_t b, std::size_t e) {
  auto& p = particles;
  const double half = 0.5 * dt, g = gravity;
  for (std::size_t i = b; i < e; ++i) {
    const double im = p.inv_mass[i];
    p.vx[i] += half * p.fx[i] * im;
    p.vy[i] += half * p.fy[i] * im;
    p.vz[i] += half * (p.fz[i] * im - g);
    cap_speed(speed_limit, p.vx[i], p.vy[i], p.vz[i]);
  }
  if (p.rotations)
    for (std::size_t i = b; i < e; ++i) {
      const double ii = p.inv_inertia[i];
      p.wx[i] += half * p.tx[i] * ii;
      p.wy[i] += half * p.ty[i] * ii;
      p.wz[i] += half * p.tz[i] * ii;
    }
}

namespace {

// kick_drift's translational pass without the speed cap, on plain arrays so that
// it vectorises (the capped loop's branch and sqrt kept it scalar: 5.5 ns a
// particle, a quarter of the non-force time of a step). Pending is a template
// argument: the two half kicks are the same operations, in the same order, as
// kick() followed by the first half kick.
template <bool Pending>
int kick_drift_uncapped(std::size_t b, std::size_t e, double dt, double g, double limit,
                        const double* __restrict fx, const double* __restrict fy, const double* __restrict fz,
                        const double* __restrict inv_mass, double* __restrict vx, double* __restrict vy,
                        double* __restrict vz, double* __restrict x, double* __restrict y, double* __restrict z,
                        const double* __restrict xb, const double* __restrict yb, const double* __restrict zb) {
  const double half = 0.5 * dt;
  int far = 0;
  for (std::size_t i = b; i < e; ++i) {
    const double im = inv_mass[i];
    const double ax = half * fx[i] * im, ay = half * fy[i] * im, az = half * (fz[i] * im - g);
    double vxi = vx[i], vyi = vy[i], vzi = vz[i];
    if (Pending) { vxi += ax; vyi += ay; vzi += az; }
    vxi += ax; vyi += ay; vzi += az;
    vx[i] = vxi; vy[i] = vyi; vz[i] = vzi;
    const double xi = x[i] + dt * vxi, yi = y[i] + dt * vyi, zi = z[i] + dt * vzi;
    x[i] = xi; y[i] = yi; z[i] = zi;
    const double dx = xi - xb[i], dy = yi - yb[i], dz = zi - zb[i];
    far |= !(dx * dx + dy * dy + dz * dz <= limit);  // also for NaN
  }
  return far;
}

}  // namespace

// The previous step's second half kick (if `pending`), then this step's first
// half kick and drift, in one pass; true if a particle moved beyond half the skin.
bool System::kick_drift(std::size_t b, std::size_t e, bool pending) {
  auto& p = particles;
  const double half = 0.5 * dt, g = gravity, limit = 0.25 * skin * skin;
  bool far = false;
  if (speed_limit <= 0) {
    auto* fn = pending ? kick_drift_uncapped<true> : kick_drift_uncapped<false>;
    far = fn(b, e, dt, g, limit, p.fx.data(), p.fy.data(), p.fz.data(), p.inv_mass.data(), p.vx.data(), p.vy.data(),
             p.vz.data(), p.x.data(), p.y.data(), p.z.data(), list.x_built.data(), list.y_built.data(),
             list.z_built.data()) != 0;
  } else {
    for (std::size_t i = b; i < e; ++i) {
      const double im = p.inv_mass[i];
      const double ax = half * p.fx[i] * im, ay = half * p.fy[i] * im, az = half * (p.fz[i] * im - g);
      double vx = p.vx[i], vy = p.vy[i], vz = p.vz[i];
      if (pending) {  // same operations, in the same order, as kick()
        vx += ax; vy += ay; vz += az;
        cap_speed(speed_limit, vx, vy, vz);
      }
      vx += ax; vy += ay; vz += az;
      p.vx[i] = vx; p.vy[i] = vy; p.vz[i] = vz;
      const double x = p.x[i] + dt * vx, y = p.y[i] + dt * vy, z = p.z[i] + dt * vz;
      p.x[i] = x; p.y[i] = y; p.z[i] = z;
      const double dx = x - list.x_built[i], dy = y - list.y_built[i], dz = z - list.z_built[i];
      far |= !(dx * dx + dy * dy + dz * dz <= limit);  // also true for NaN
    }
  }
  if (p.rotations)
    for (std::size_t i = b; i < e; ++i) {
      const double ii = p.inv_inertia[i];
      const double ax = half * p.tx[i] * ii, ay = half * p.ty[i] * ii, az = half * p.tz[i] * ii;
      if (pending) { p.wx[i] += ax; p.wy[i] += ay; p.wz[i] += az; }
      p.wx[i] += ax; p.wy[i] += ay; p.wz[i] += az;
    }
  return far;
}

Fault System::advance(long long steps) {
  if (steps <= 0) return {};
  auto& p = particles;
  Fault fault;
  bool stop = false, glued_moved = false;
  std::vector<char> moved(threads, 0);
  overlap_message_.clear();
  prepare_force_buffers();
  if (timing.threads.size() < std::size_t(threads)) timing.threads.resize(threads);
  if (row_classes_.size() < std::size_t(threads)) row_classes_.resize(threads);
  // A frictional pass updates the tangential springs in place and cannot be undone:
  // there, nothing is computed ahead of the other threads' integration.
  const bool ahead_allowed = threads > 1 && !p.rotations;
  // One parallel region for all steps, with barriers of our own (team_barrier.h says
  // why not OpenMP's). A step:
  // 1. each thread integrates its rows (those not integrated ahead, step 4), refreshes
  //    the ghost images of their sources and zeroes its rows' forces; the last thread,
  //    which owns the images of the glued particles, advances the clock and moves the
  //    walls; then it arrives;
  // 2. before waiting for the others, it computes the forces of its interior rows
  //    (classify_rows), which read nothing another thread has just written: a thread
  //    that integrates faster does not idle. If the wait then shows that the list must
  //    be rebuilt, that pass is undone;
  // 3. after the wait: the list rebuild if one is due (serial parts on thread 0,
  //    between further barriers), then the boundary rows;
  // 4. it arrives, and before waiting for the others it integrates for the next step
  //    its early rows (classify_rows: rows no other thread reads, whose forces are
  //    therefore complete), and refreshes their ghost images; after the wait, each
  //    thread adds to its other (late) rows what the others' buffers hold for them,
  //    and step 1 of the next step integrates those.
  // No thread writes the forces of another's rows: those go to its remote buffer.
  // So both meetings of a step are split in two, with work in between that needs
  // nobody else's: a thread that is ahead (a faster core, less work this step) does
  // not idle. After a fault the early rows may be half a step ahead (the run stops).
  // Steps alternate between two sets of buffers, so that a thread may fill the next
  // set while another still reads the last one in step 4.
  TeamBarrier team(threads);
#pragma omp parallel num_threads(threads) if (threads > 1)
  {
    const int t = omp_get_thread_num();
    const int glue_thread = this->glue_thread();
    bool overlapped = false;
    // The rows and the barrier are for `threads` threads; a runtime that gives
    // fewer (OMP_THREAD_LIMIT, nesting) must not start the loop (all threads see the same).
    const bool full_team = omp_get_num_threads() == std::max(1, threads);
    if (!full_team && t == 0) fault.message = "the OpenMP runtime gave " + std::to_string(omp_get_num_threads()) +
                                              " threads for dem/threads = " + std::to_string(threads) +
                                              " (OMP_THREAD_LIMIT?)";
    // Forces on glued particles are never written (pair_forces): only one thread's
    // ghost slots need zeroing.
    auto zero_own_forces = [&] {
      zero_forces(row_split_[t], row_split_[t + 1]);
      if (threads == 1) zero_forces(p.n_real, p.n_total);
    };
    auto& classes = row_classes_[t];
    double mark = omp_get_wtime();  // busy since (the region's start, the last barrier)
    bool early_done = false, early_far = false;  // the early rows integrated in the last step's tail
    for (long long s = 0; s < steps && full_team; ++s) {
      const int parity = int(s & 1);
      // Each thread integrates the rows whose forces it wrote.
      if (threads == 1) {
        moved[t] = kick_drift(row_split_[t], row_split_[t + 1], s > 0);
      } else {
        if (classes.split != split_version_) classify_rows(t);
        // Early ghosts have mobile sources only (classify_rows): no need to wait for the walls.
        if (!early_done) early_far = integrate_runs(classes.early_rows, classes.early_ghosts, s > 0);
        bool far = early_far;
        for (const auto& [b, e] : classes.late_rows) far |= kick_drift(b, e, s > 0);
        moved[t] = far;
      }
      if (t == glue_thread) {
        ++step;
        ++list.steps_since_sort;
        set_glued_kinematics();
        glued_moved = glued_moved_far();
      }
      if (threads == 1) {
        refresh_ghosts(ghost_split_[t], ghost_split_[t + 1]);
        zero_own_forces();
      } else {
        for (const auto& [b, e] : classes.late_ghosts) refresh_ghosts(b, e);
        for (const auto& [b, e] : classes.late_rows) zero_forces(b, e);
      }
      early_done = false;
      double t0 = omp_get_wtime();
      auto& clock = timing.threads[t];
      clock.integrate_seconds += t0 - mark;
      clock.busy_since_balance += t0 - mark;
      const unsigned ticket = team.arrive();
      // This set was emptied in step 4 two steps ago, a barrier since.
      if (threads > 1) remote_[parity * threads + t].touched.clear();
      const bool ahead = ahead_allowed && !moved[t];
      if (ahead) {
        if (classes.split != split_version_) classify_rows(t);
        pair_pass(t, parity, classes.interior);
      }
      const double t_ahead = omp_get_wtime();
      clock.pair_seconds += t_ahead - t0;
      clock.busy_since_balance += t_ahead - t0;
      team.wait(ticket);
      clock.wait_seconds += omp_get_wtime() - t_ahead;
      // Every thread takes the same decision from the same flags.
      const bool rebuild = glued_moved || std::any_of(moved.begin(), moved.end(), [](char m) { return m != 0; });
      if (rebuild) {
        if (ahead) discard_pair_pass(t, parity);
        if (t == 0) {
          fault = particle_outside();
          stop = bool(fault);
        }
        team.wait();
        if (stop) break;
        const double t1 = omp_get_wtime();
        rebuild_list(t, team);  // new rows, ghosts (refreshed) and ghost slots; ends with a barrier
        if (t == 0) {
          timing.list_seconds += omp_get_wtime() - t1;
          ++timing.list_builds;
        }
        // No barrier before the forces: each thread zeroes and then writes only its
        // own rows (and glued, for the glue thread) and its own remote buffers.
        zero_own_forces();
      }
      t0 = omp_get_wtime();
      if (threads == 1) {
        p.rotations ? pair_forces<true, false>(t) : pair_forces<false, false>(t);
      } else {
        if (classes.split != split_version_) classify_rows(t);
        if (!ahead || rebuild) pair_pass(t, parity, classes.interior);
        pair_pass(t, parity, classes.boundary);
      }
      const double t2 = omp_get_wtime();
      clock.pair_seconds += t2 - t0;
      clock.busy_since_balance += t2 - t0;
      const unsigned ticket_forces = team.arrive();
      // The early rows' forces are complete: their integration for the next step
      // needs nobody else's, and nobody else reads them.
      double t_tail = t2;
      if (threads > 1 && s + 1 < steps) {
        early_far = integrate_runs(classes.early_rows, classes.early_ghosts, true);
        early_done = true;
        t_tail = omp_get_wtime();
        clock.integrate_seconds += t_tail - t2;
        clock.busy_since_balance += t_tail - t2;
      }
      team.wait(ticket_forces);
      mark = omp_get_wtime();
      clock.wait_seconds += mark - t_tail;
      // Every thread reads the same overlap_message_ here: it is written only in
      // pair_forces (before the barrier) and cleared only after the region.
      if (!overlap_message_.empty()) {
        overlapped = true;
        break;
      }
      if (threads > 1) add_remote_forces(t, parity);  // into this thread's rows; the next kick needs only those
      else fold_ghost_forces();
      const double t3 = omp_get_wtime();
      clock.remote_seconds += t3 - mark;
      clock.busy_since_balance += t3 - mark;
      mark = t3;
    }
    if (full_team && !stop && !overlapped) kick(row_split_[t], row_split_[t + 1]);  // the last step's second half kick
  }
  if (!overlap_message_.empty()) {
    fault.message = overlap_message_ + " at t = " + std::to_string(time()) + " s";
    overlap_message_.clear();
    worst_overlap_ = 0;
  }
  return fault;
}

Fault System::particle_outside() const {
  const auto& p = particles;
  for (std::size_t i = 0; i < p.n_mobile; ++i)
    if (geometry.outside(p.x[i], p.y[i], p.z[i], p.radius[i])) {
      std::ostringstream os;
      os << "particle " << p.id[i] << " at (" << p.x[i] << ", " << p.y[i] << ", " << p.z[i] << ") m is "
         << (std::isfinite(p.x[i] + p.y[i] + p.z[i]) ? "outside the domain" : "NaN") << " at t = " << time() << " s";
      return {os.str()};
    }
  return {};
}

double System::kinetic_energy() const {
  const auto& p = particles;
  double e = 0;
  for (std::size_t i = 0; i < p.n_mobile; ++i) {
    e += 0.5 / p.inv_mass[i] * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i]);
    if (p.rotations)
      e += 0.5 / p.inv_inertia[i] * (p.wx[i] * p.wx[i] + p.wy[i] * p.wy[i] + p.wz[i] * p.wz[i]);
  }
  return e;
}

double System::gravitational_energy() const {
  const auto& p = particles;
  double e = 0;
  for (std::size_t i = 0; i < p.n_mobile; ++i) e += gravity * p.z[i] / p.inv_mass[i];
  return e;
}

std::vector<ContactRecord> System::contacts() const {
  const auto& p = particles;
  std::vector<ContactRecord> out;
  constexpr int S = Particles::spring_slots;
  for (std::size_t i = 0; i < p.n_mobile; ++i) {
    const double ai = p.radius[i];
    for (std::uint32_t k = list.row_start[i]; k < list.row_start[i + 1]; ++k) {
      const std::uint32_t j = list.partner[k];
      const double rx = p.x[i] - p.x[j], ry = p.y[i] - p.y[j], rz = p.z[i] - p.z[j];
      const double d = std::sqrt(rx * rx + ry * ry + rz * rz), sum = ai + p.radius[j];
      if (d >= sum) continue;
      const double nx = rx / d, ny = ry / d, nz = rz / d;
      const double vn = (p.vx[i] - p.vx[j]) * nx + (p.vy[i] - p.vy[j]) * ny + (p.vz[i] - p.vz[j]) * nz;
      const double fn = std::max(0.0, contact.kn * (sum - d) - contact.gamma_n * vn);
      ContactRecord c{p.id[i], p.id[j], fn * nx, fn * ny, fn * nz, -rx, -ry, -rz};
      if (p.rotations)  // the elastic part of the tangential force, capped
        for (int s = 0; s < S; ++s)
          if (p.spring_partner[i * S + s] == p.id[j]) {
            double ftx = -contact.kt * p.spring_x[i * S + s], fty = -contact.kt * p.spring_y[i * S + s],
                   ftz = -contact.kt * p.spring_z[i * S + s];
            const double ft = std::sqrt(ftx * ftx + fty * fty + ftz * ftz), cap = contact.friction * fn;
            if (ft > cap) { ftx *= cap / ft; fty *= cap / ft; ftz *= cap / ft; }
            c.fx += ftx; c.fy += fty; c.fz += ftz;
          }
      out.push_back(c);
    }
    auto wall = [&](double delta, double nx, double ny, double nz, std::int64_t wall_id) {
      if (delta <= 0) return;
      const double vn = p.vx[i] * nx + p.vy[i] * ny + p.vz[i] * nz;
      const double fn = std::max(0.0, contact.kn * delta - contact.gamma_n * vn);
      const double reach = ai - delta;  // centre to contact point
      out.push_back({p.id[i], wall_id, fn * nx, fn * ny, fn * nz, -reach * nx, -reach * ny, -reach * nz});
    };
    wall(ai - p.z[i], 0, 0, 1, -1);
    if (geometry.ring()) {
      const double rr = std::hypot(p.x[i], p.y[i]);
      wall(ai - (rr - geometry.r_in), p.x[i] / rr, p.y[i] / rr, 0, -2);
      wall(ai - (geometry.r_out - rr), -p.x[i] / rr, -p.y[i] / rr, 0, -3);
    }
  }
  return out;
}

double System::elastic_energy() const {
  double e = 0;
  const auto& p = particles;
  for (std::size_t i = 0; i < p.n_mobile; ++i) {
    for (std::uint32_t k = list.row_start[i]; k < list.row_start[i + 1]; ++k) {
      const std::uint32_t j = list.partner[k];
      const double d = std::sqrt((p.x[i] - p.x[j]) * (p.x[i] - p.x[j]) + (p.y[i] - p.y[j]) * (p.y[i] - p.y[j]) +
                                 (p.z[i] - p.z[j]) * (p.z[i] - p.z[j]));
      const double delta = p.radius[i] + p.radius[j] - d;
      if (delta > 0) e += 0.5 * contact.kn * delta * delta;
    }
    auto wall = [&](double delta) { if (delta > 0) e += 0.5 * contact.kn * delta * delta; };
    wall(p.radius[i] - p.z[i]);
    if (geometry.ring()) {
      const double rr = std::hypot(p.x[i], p.y[i]);
      wall(p.radius[i] - (rr - geometry.r_in));
      wall(p.radius[i] - (geometry.r_out - rr));
    }
  }
  for (std::size_t q = 0; q < p.spring_partner.size(); ++q)
    if (p.spring_partner[q] >= 0)
      e += 0.5 * contact.kt *
           (p.spring_x[q] * p.spring_x[q] + p.spring_y[q] * p.spring_y[q] + p.spring_z[q] * p.spring_z[q]);
  return e;
}


}  // namespace shearband::dem
// clang-format on

#pragma once
// Uniform 2D square grid over a rectangle, the neighbourhood stencil and the
// one-bit-per-bond store. On a uniform grid every node has the same neighbour
// offsets, so a neighbourhood is a stencil; no per-bond index lists exist.
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "core/hd.hpp"

namespace peritherm {

// Nodes sit at cell centres: node (i, j) at (x0 + (i + 1/2) dx, y0 + (j + 1/2) dx),
// i in [0, nx), j in [0, ny); node index n = j * nx + i (x fastest).
struct Grid {
  int nx = 0, ny = 0;
  double dx = 0;          // grid spacing (m)
  double x0 = 0, y0 = 0;  // lower-left corner of the rectangle (m)

  static Grid rectangle(double length, double width, double dx, double x0, double y0);
  std::size_t size() const { return static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny); }
  double x(int i) const { return x0 + (i + 0.5) * dx; }
  double y(int j) const { return y0 + (j + 0.5) * dx; }
  double xn(std::size_t n) const { return x(static_cast<int>(n % nx)); }
  double yn(std::size_t n) const { return y(static_cast<int>(n / nx)); }
  std::size_t index(int i, int j) const { return static_cast<std::size_t>(j) * nx + i; }
  double node_volume() const { return dx * dx; }  // per unit thickness
  double length() const { return nx * dx; }
  double width() const { return ny * dx; }
};

struct StencilOffset {
  int di = 0, dj = 0;      // integer offset
  double xi_x = 0, xi_y = 0;  // reference bond vector xi (m)
  double length = 0;       // |xi| (m)
  double micromodulus = 0; // conical factor max(0, 1 - |xi|/delta)  (Eq. 7)
  double volume_factor = 0;// HHB partial-volume factor in [0, 1]
  int opposite = -1;       // index of the offset (-di, -dj)
};

// Offsets within delta + dx/2 (136 for m = 6). Offsets that carry force
// (micromodulus > 0, i.e. |xi| < delta) come first: [0, force_count).
struct Stencil {
  double horizon = 0;
  double dx = 0;
  int m = 0;
  std::vector<StencilOffset> offsets;
  int force_count = 0;

  static Stencil build(double horizon, int m);
  int size() const { return static_cast<int>(offsets.size()); }
  int words_per_node() const { return (size() + 31) / 32; }
};

// Bond state: bit (n, k) is 1 while the bond from node n along offset k exists
// and is intact. Bonds to positions outside the grid start cleared, so a
// kernel needs no bounds check beyond the bit. Breaking clears both halves.
class BondState {
 public:
  BondState() = default;
  BondState(const Grid& g, const Stencil& s);

  int words_per_node() const { return w_; }
  bool intact(std::size_t n, int k) const { return (bits_[n * w_ + (k >> 5)] >> (k & 31)) & 1u; }
  // Neighbour index of node n along offset k (valid only where the bond exists initially).
  std::size_t neighbour(std::size_t n, int k) const;
  // Clears the bond and its twin; returns true if it was intact.
  bool break_bond(std::size_t n, int k);
  std::size_t count_intact() const;
  std::span<const std::uint32_t> words() const { return bits_; }
  // Write access marks the state changed (a new version): take the span, write,
  // and let it go before the state is next read by a backend (prepare).
  std::span<std::uint32_t> words_mut() {
    touch();
    return bits_;
  }
  const Grid& grid() const { return *grid_; }
  const Stencil& stencil() const { return *stencil_; }
  // A number that changes whenever the bits may have changed (break_bond,
  // words_mut), unique over all bond states of the process: a backend that
  // holds a copy of the bits (the CUDA model's device bits) compares it with
  // the version it copied, and copies again only when they differ. A copy of
  // a state carries its version (and its bits).
  std::uint64_t version() const { return version_; }
  void touch();

 private:
  const Grid* grid_ = nullptr;
  const Stencil* stencil_ = nullptr;
  int w_ = 0;
  std::vector<std::uint32_t> bits_;
  std::uint64_t version_ = 0;
};

// Calls f(k) for every set bit k of one node's bond words, in increasing k:
// `node_words` points at the node's first word, `nwords` words are visited and
// the last is masked with `lastmask` (e.g. to the force-carrying offsets).
// The one loop of the stencil kernels (no per-bond index lists).
template <class F>
inline void for_each_set_bond(const std::uint32_t* node_words, int nwords, std::uint32_t lastmask, F&& f) {
  for (int q = 0; q < nwords; ++q) {
    std::uint32_t w = node_words[q];
    if (q == nwords - 1) w &= lastmask;
    while (w) {
      const int k = 32 * q + __builtin_ctz(w);
      w &= w - 1;
      f(k);
    }
  }
}

// Damage D_i of Eq. 11 over the force-carrying bonds, weighted by the HHB
// partial volumes; the denominator counts the bonds that existed initially
// (inside the grid), so an intact boundary node has D = 0.
void compute_damage(const Grid& g, const Stencil& s, const BondState& b, std::span<double> damage);

// Eq. 11 at node (i, j) of an nx x ny grid, the one definition (host-device:
// compute_damage and the CUDA backend's damage kernel call it). K force-
// carrying offsets (di, dj, HHB volume factor vf); `words` the node's bond
// words. Additions in increasing k, then one division: the same bits on both.
PERITHERM_HD inline double node_damage(int i, int j, int nx, int ny, int K, const int* di, const int* dj,
                                       const double* vf, const std::uint32_t* words) {
  double all = 0, alive = 0;
  for (int k = 0; k < K; ++k) {
    const int ii = i + di[k], jj = j + dj[k];
    if (ii < 0 || ii >= nx || jj < 0 || jj >= ny) continue;
    all = hd::add_rn(all, vf[k]);
    if ((words[k >> 5] >> (k & 31)) & 1u) alive = hd::add_rn(alive, vf[k]);
  }
  return all > 0 ? hd::sub_rn(1.0, hd::div_rn(alive, all)) : 0.0;
}

// Does bond p-q cross the pre-crack a-b? (grid.cpp says how a node on the line counts)
bool bond_crosses_segment(double px, double py, double qx, double qy, double ax, double ay, double bx, double by);

// A straight pre-crack: every bond whose segment crosses it starts broken.
// Returns the number of bonds broken. Only nodes within the longest bond of
// the pre-crack's bounding box are tested (the others cannot reach it).
std::size_t cut_bonds_crossing(const Grid& g, const Stencil& s, BondState& b, double ax, double ay,
                               double bx, double by);

}  // namespace peritherm

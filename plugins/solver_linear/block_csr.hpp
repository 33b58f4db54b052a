#pragma once
// The product y = A x of a sparse matrix with two rows per node (x, y
// interleaved, as K of linear_pcg and the finest level of sa_amg), stored in
// 2x2 blocks: one column index per block instead of one per entry, and x read
// in pairs. The PD stencil couples each node to about 108 others with a full
// 2x2 block, so this is the same product with a quarter of the index loads.
//
// Bit-identical to Eigen's row-major sparse x dense product of the matrix it
// was built from: row 2r of the block form sums the same products in the same
// order (the blocks in increasing column, then the block's two columns), each
// added on its own (no pairwise sums that would change the rounding); an entry
// missing from the source matrix is a stored 0, and x + 0 * y == x for finite
// y. So iterates, stopping and crack paths are unchanged (test "block_csr").
//
// Measured (docs/performance.md, session 11): 67.5k nodes, m = 6 (36 M
// entries), the 2-core VM: 25.1 -> 17.5 ms at one thread, 13.7 -> 8.9 ms at two.
//
// Symmetric blocks: a bond's block of K is c e e^T, so a01 == a10 in every block of the PD
// operator (a pinned node's identity block too). When every block's a01 and a10 are the same
// double bit for bit, each block is stored as three values (a00, a01, a11) and a01 serves both
// rows: the same products in the same order, 28 instead of 36 bytes a block (the product is
// bound by memory traffic). One block that differs (a general matrix, or a refresh that makes
// one) keeps, or turns the storage back to, four values a block.
//
// BlockCsr2T<float> (BlockCsr2f) stores the blocks rounded to float and multiplies in double (the
// products and sums of a double matrix whose entries are the rounded ones): a fixed linear operator
// with half the value traffic, for a preconditioner's products (sa_amg's `fine_fp32`), never K's.
#include <Eigen/Sparse>
#include <omp.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <vector>

#include "core/error.hpp"

namespace peritherm::linear {

template <class V>
class BlockCsr2T {
 public:
  using SpMat = Eigen::SparseMatrix<double, Eigen::RowMajor>;

  // From A (2R x 2R, row-major, compressed): block row r holds rows 2r and
  // 2r + 1, block column s columns 2s and 2s + 1.
  void assign(const SpMat& A) {
    PERITHERM_VERIFY(A.rows() == A.cols() && A.rows() % 2 == 0 && A.isCompressed(),
                     "block_csr: the matrix must be square, compressed, with two rows per node");
    const long R = static_cast<long>(A.rows() / 2);
    rows_ = R;
    outer_.resize(static_cast<std::size_t>(R) + 1);
    outer_[0] = 0;
    // count the distinct block columns of each block row, and whether its blocks are symmetric
    // (one pass over A)
    bool symmetric = true;
#pragma omp parallel for schedule(static) reduction(&& : symmetric)
    for (long r = 0; r < R; ++r) {
      long n = 0;
      const bool sym = row_symmetric(A, r, &n);  // called for every row: it counts
      outer_[static_cast<std::size_t>(r) + 1] = n;
      symmetric = symmetric && sym;
    }
    for (long r = 0; r < R; ++r) outer_[r + 1] += outer_[r];
    // resize, not assign: a matrix of the same size reuses the memory (no page faults) and
    // every block is written below
    col_.resize(static_cast<std::size_t>(outer_[R]));
    stride_ = symmetric ? 3 : 4;
    val_.resize(static_cast<std::size_t>(stride_) * static_cast<std::size_t>(outer_[R]));
#pragma omp parallel for schedule(static)
    for (long r = 0; r < R; ++r) fill_row(A, r, false);
  }

  // After A's values changed in block rows `rows` only, its pattern kept (linear_pcg's
  // incremental update: entries set to zero in place): those block rows again.
  void refresh(const SpMat& A, const std::vector<long>& rows) {
    PERITHERM_VERIFY(A.rows() == 2 * rows_ && A.cols() == 2 * rows_, "block_csr: refresh with another matrix size");
    if (stride_ == 3) {  // a refreshed block that is no longer symmetric: four values a block again
      bool symmetric = true;
#pragma omp parallel for schedule(static) reduction(&& : symmetric) if (rows.size() > 64)
      for (std::size_t k = 0; k < rows.size(); ++k) symmetric = symmetric && row_symmetric(A, rows[k]);
      if (!symmetric) {
        assign(A);
        return;
      }
    }
    bool ok = true;
#pragma omp parallel for schedule(static) reduction(&& : ok) if (rows.size() > 64)
    for (std::size_t k = 0; k < rows.size(); ++k) ok = ok && fill_row(A, rows[k], true);
    PERITHERM_VERIFY(ok, "block_csr: refresh of a row whose pattern changed");
  }

  long rows() const { return rows_; }  // block rows (nodes)
  bool empty() const { return outer_.empty(); }
  void clear() {
    outer_.clear(), col_.clear(), val_.clear();
    stride_ = 4;
    outer_.shrink_to_fit(), col_.shrink_to_fit(), val_.shrink_to_fit();
    rows_ = 0;
  }

  // y = A x
  void multiply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
    PERITHERM_VERIFY(x.size() == 2 * rows_, "block_csr: vector of the wrong size");
    y.resize(2 * rows_);
    if (stride_ == 3)
      product<3, 1, 2>(x.data(), y.data());
    else
      product<4, 2, 3>(x.data(), y.data());
  }

  // three values a block (a00, a01, a11; a10 == a01), else four
  bool symmetric_blocks() const { return stride_ == 3; }

 private:
  // y = A x with S values a block, a10 at slot I10 and a11 at I11 of it.
  // Each thread's rows in two halves walked side by side (row r with row r + half): two
  // sequential streams of blocks, whose sums (each row's in its own order) do not wait on each
  // other. Each row adds the same products in the same order as a row-by-row loop: the same bits
  // (tests "block_csr"). Adjacent rows side by side were slower (docs/performance.md, session 21).
  template <int S, int I10, int I11>
  void product(const double* xv, double* yv) const {
    const long* op = outer_.data();
    const int* cp = col_.data();
    const V* vp = val_.data();
    const long R = rows_;
    auto add = [&](long q, double& s0, double& s1) {
      const V* v = vp + S * q;
      const double* xx = xv + 2 * static_cast<long>(cp[q]);
      s0 += static_cast<double>(v[0]) * xx[0];
      s0 += static_cast<double>(v[1]) * xx[1];
      s1 += static_cast<double>(v[I10]) * xx[0];
      s1 += static_cast<double>(v[I11]) * xx[1];
    };
    auto rows = [&](long lo, long hi) {  // rows lo .. hi - 1
      const long h = (hi - lo) / 2;
      for (long r = lo; r < lo + h; ++r) {
        const long r2 = r + h;
        double a0 = 0, a1 = 0, b0 = 0, b1 = 0;
        long qa = op[r], qb = op[r2];
        const long ea = op[r + 1], eb = op[r2 + 1];
        const long common = std::min(ea - qa, eb - qb);
        for (long k = 0; k < common; ++k, ++qa, ++qb) {
          add(qa, a0, a1);
          add(qb, b0, b1);
        }
        for (; qa < ea; ++qa) add(qa, a0, a1);
        for (; qb < eb; ++qb) add(qb, b0, b1);
        yv[2 * r] = a0, yv[2 * r + 1] = a1;
        yv[2 * r2] = b0, yv[2 * r2 + 1] = b1;
      }
      for (long r = lo + 2 * h; r < hi; ++r) {  // an odd count: the last row alone
        double s0 = 0, s1 = 0;
        for (long q = op[r]; q < op[r + 1]; ++q) add(q, s0, s1);
        yv[2 * r] = s0, yv[2 * r + 1] = s1;
      }
    };
#pragma omp parallel if (R > 2000)
    {
      const long T = omp_get_num_threads(), t = omp_get_thread_num();
      rows(R * t / T, R * (t + 1) / T);
    }
  }

  // Every block of block row r has a01 and a10 equal bit for bit (a missing entry is a 0.0);
  // `blocks`: also the number of its blocks (distinct block columns).
  static bool row_symmetric(const SpMat& A, long r, long* blocks = nullptr) {
    bool ok = true;
    long last = -1, n = 0;
    std::uint64_t a01 = 0, a10 = 0;
    auto bits = [](double v) { return std::bit_cast<std::uint64_t>(v); };
    for_each_entry(A, r, [&](long c, int slot, double v) {
      if (c != last) {
        ok = ok && a01 == a10;
        last = c, a01 = a10 = bits(0.0), ++n;
      }
      if (slot == 1) a01 = bits(v);
      if (slot == 2) a10 = bits(v);
    });
    if (blocks) *blocks = n;
    return ok && a01 == a10;
  }

  // The entries of rows 2r and 2r + 1 of A in block-column order (both rows' columns are
  // sorted: a merge), as f(block column, slot 0..3 = a00 a01 a10 a11, value).
  template <class F>
  static void for_each_entry(const SpMat& A, long r, F&& f) {
    using SI = SpMat::StorageIndex;
    const SI* op = A.outerIndexPtr();
    const SI* ip = A.innerIndexPtr();
    const double* av = A.valuePtr();
    SI a = op[2 * r], ae = op[2 * r + 1], b = op[2 * r + 1], be = op[2 * r + 2];
    while (a < ae || b < be) {
      const bool from_a = b >= be || (a < ae && ip[a] / 2 <= ip[b] / 2);
      const SI p = from_a ? a++ : b++;
      f(static_cast<long>(ip[p] / 2), (from_a ? 0 : 2) + static_cast<int>(ip[p] % 2), av[p]);
    }
  }

  // Block row r from A; `check`: the block columns must be the stored ones (refresh), else
  // they are written (assign). False if the row does not fit the stored layout.
  bool fill_row(const SpMat& A, long r, bool check) {
    long q = outer_[r] - 1, last = -1;
    bool ok = true;
    for_each_entry(A, r, [&](long c, int slot, double v) {
      if (!ok) return;
      if (c != last) {
        ++q, last = c;
        if (q >= outer_[r + 1] || (check && col_[q] != c)) {
          ok = false;
          return;
        }
        col_[q] = static_cast<int>(c);
        for (int e = 0; e < stride_; ++e) val_[stride_ * q + e] = V(0);
      }
      // stride 3: a10 (slot 2) is a01, already stored; a11 goes to slot 2
      if (stride_ == 4 || slot != 2) val_[stride_ * q + (stride_ == 3 && slot == 3 ? 2 : slot)] = static_cast<V>(v);
    });
    return ok && q == outer_[r + 1] - 1;
  }

  long rows_ = 0;
  std::vector<long> outer_;   // block row r: blocks outer_[r] .. outer_[r + 1] - 1
  std::vector<int> col_;      // block column (node) of each block
  std::vector<V> val_;        // per block a00, a01, a10, a11 (stride 4) or a00, a01, a11 (stride 3)
  int stride_ = 4;
};

using BlockCsr2 = BlockCsr2T<double>;
using BlockCsr2f = BlockCsr2T<float>;

}  // namespace peritherm::linear

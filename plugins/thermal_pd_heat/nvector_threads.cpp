// CVODE's vector operations on OpenMP threads (see nvector_threads.hpp).
#include "nvector_threads.hpp"

#include <nvector/nvector_serial.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <vector>

namespace peritherm::plugins::nvthreads {

namespace {

// A serial vector that is a view of elements [off, off + len) of another's data
struct View {
  _N_VectorContent_Serial content{};
  _generic_N_Vector vec{};
  View() = default;
  void set(N_Vector src, long off, long len) {
    content.length = static_cast<sunindextype>(len);
    content.own_data = SUNFALSE;
    content.data = NV_DATA_S(src) + off;
    vec.content = &content;
    vec.ops = src->ops;
    vec.sunctx = src->sunctx;
  }
  N_Vector get() { return &vec; }
};

long length(N_Vector v) { return static_cast<long>(NV_LENGTH_S(v)); }

bool threaded(long n) { return n >= kMinThreaded && omp_get_max_threads() > 1; }

// f(parts, t) on each thread t's part of the vectors vs (the same vector twice gets the same view, so
// SUNDIALS' in-place branches, which compare the pointers, take the same path as on the whole); a
// short vector or one thread: f(vs, 0) on the whole vectors, SUNDIALS' serial call itself
template <int K, class F>
void on_parts(N_Vector const (&vs)[K], F&& f) {
  const long n = length(vs[0]);
  if (!threaded(n)) {
    N_Vector whole[K];
    std::copy(vs, vs + K, whole);
    f(whole, 0);
    return;
  }
#pragma omp parallel
  {
    const long T = omp_get_num_threads(), t = omp_get_thread_num();
    const long lo = n * t / T, hi = n * (t + 1) / T;
    View views[K];
    N_Vector part[K];
    for (int a = 0; a < K; ++a) {
      int same = -1;
      for (int b = 0; b < a; ++b)
        if (vs[b] == vs[a]) same = b;
      if (same >= 0) {
        part[a] = part[same];
      } else {
        views[a].set(vs[a], lo, hi - lo);
        part[a] = views[a].get();
      }
    }
    if (hi > lo) f(part, static_cast<int>(t));
  }
}

// ---- element by element: SUNDIALS' serial functions on the parts
void linear_sum(realtype a, N_Vector x, realtype b, N_Vector y, N_Vector z) {
  on_parts({x, y, z}, [&](N_Vector* p, int) { N_VLinearSum_Serial(a, p[0], b, p[1], p[2]); });
}
void constant(realtype c, N_Vector z) {
  on_parts({z}, [&](N_Vector* p, int) { N_VConst_Serial(c, p[0]); });
}
template <void (*Op)(N_Vector, N_Vector, N_Vector)>
void binary(N_Vector x, N_Vector y, N_Vector z) {
  on_parts({x, y, z}, [&](N_Vector* p, int) { Op(p[0], p[1], p[2]); });
}
template <void (*Op)(N_Vector, N_Vector)>
void unary(N_Vector x, N_Vector z) {
  on_parts({x, z}, [&](N_Vector* p, int) { Op(p[0], p[1]); });
}
void scale(realtype c, N_Vector x, N_Vector z) {
  on_parts({x, z}, [&](N_Vector* p, int) { N_VScale_Serial(c, p[0], p[1]); });
}
void add_const(N_Vector x, realtype b, N_Vector z) {
  on_parts({x, z}, [&](N_Vector* p, int) { N_VAddConst_Serial(p[0], b, p[1]); });
}
void compare(realtype c, N_Vector x, N_Vector z) {
  on_parts({x, z}, [&](N_Vector* p, int) { N_VCompare_Serial(c, p[0], p[1]); });
}
// every part computes its inverses; true only if no element was 0 (an order-free "and")
booleantype inv_test(N_Vector x, N_Vector z) {
  std::atomic<bool> zero{false};
  on_parts({x, z}, [&](N_Vector* p, int) {
    if (N_VInvTest_Serial(p[0], p[1]) == SUNFALSE) zero = true;
  });
  return zero ? SUNFALSE : SUNTRUE;
}

// ---- order-free reductions: per part, then the parts in order
template <realtype (*Op)(N_Vector), bool Max>
realtype extreme(N_Vector x) {
  if (!threaded(length(x))) return Op(x);
  const int T = omp_get_max_threads();
  std::vector<realtype> part(T);
  std::vector<char> has(T, 0);
  on_parts({x}, [&](N_Vector* p, int t) {
    part[t] = Op(p[0]);
    has[t] = 1;
  });
  // the serial loops: max |x_i| from 0 (a NaN never wins), min x_i from x_0 (likewise)
  realtype r = 0;
  bool first = true;
  for (int t = 0; t < T; ++t) {
    if (!has[t]) continue;
    if (first) r = part[t], first = false;
    else if (Max ? part[t] > r : part[t] < r) r = part[t];
  }
  return r;
}

// ---- sums in fixed chunks (Sums::Chunked): f(i) summed over each chunk in order, then the chunks
template <class F>
realtype chunk_sum(long n, F&& f) {
  const long chunks = (n + kSumChunk - 1) / kSumChunk;
  std::vector<realtype> s(static_cast<std::size_t>(chunks));
#pragma omp parallel for schedule(static) if (threaded(n))
  for (long c = 0; c < chunks; ++c) {
    realtype a = 0;
    const long hi = std::min(n, (c + 1) * kSumChunk);
    for (long i = c * kSumChunk; i < hi; ++i) a += f(i);
    s[static_cast<std::size_t>(c)] = a;
  }
  realtype sum = 0;
  for (realtype a : s) sum += a;
  return sum;
}
realtype dot(N_Vector x, N_Vector y) {
  const realtype *xd = NV_DATA_S(x), *yd = NV_DATA_S(y);
  return chunk_sum(length(x), [&](long i) { return xd[i] * yd[i]; });
}
realtype wsqr_sum(N_Vector x, N_Vector w) {
  const realtype *xd = NV_DATA_S(x), *wd = NV_DATA_S(w);
  return chunk_sum(length(x), [&](long i) {
    const realtype p = xd[i] * wd[i];
    return p * p;
  });
}
realtype wsqr_sum_mask(N_Vector x, N_Vector w, N_Vector id) {
  const realtype *xd = NV_DATA_S(x), *wd = NV_DATA_S(w), *idd = NV_DATA_S(id);
  return chunk_sum(length(x), [&](long i) {
    const realtype p = xd[i] * wd[i];
    return idd[i] > 0 ? p * p : realtype(0);
  });
}
realtype wrms_norm(N_Vector x, N_Vector w) { return std::sqrt(wsqr_sum(x, w) / length(x)); }
realtype wrms_norm_mask(N_Vector x, N_Vector w, N_Vector id) {
  return std::sqrt(wsqr_sum_mask(x, w, id) / length(x));
}
realtype wl2_norm(N_Vector x, N_Vector w) { return std::sqrt(wsqr_sum(x, w)); }
realtype l1_norm(N_Vector x) {
  const realtype* xd = NV_DATA_S(x);
  return chunk_sum(length(x), [&](long i) { return std::abs(xd[i]); });
}

}  // namespace

void use_threaded_ops(N_Vector v, Sums sums) {
  N_Vector_Ops o = v->ops;
  o->nvlinearsum = linear_sum;
  o->nvconst = constant;
  o->nvprod = binary<N_VProd_Serial>;
  o->nvdiv = binary<N_VDiv_Serial>;
  o->nvscale = scale;
  o->nvabs = unary<N_VAbs_Serial>;
  o->nvinv = unary<N_VInv_Serial>;
  o->nvaddconst = add_const;
  o->nvcompare = compare;
  o->nvinvtest = inv_test;
  o->nvmaxnorm = extreme<N_VMaxNorm_Serial, true>;
  o->nvmin = extreme<N_VMin_Serial, false>;
  if (sums == Sums::Chunked) {
    o->nvdotprod = dot;
    o->nvwrmsnorm = wrms_norm;
    o->nvwrmsnormmask = wrms_norm_mask;
    o->nvwl2norm = wl2_norm;
    o->nvl1norm = l1_norm;
    o->nvwsqrsumlocal = wsqr_sum;
    o->nvwsqrsummasklocal = wsqr_sum_mask;
    o->nvdotprodlocal = dot;
    o->nvl1normlocal = l1_norm;
  }
}

}  // namespace peritherm::plugins::nvthreads

// pd_heat's CVODE vector operations on threads (plugins/thermal_pd_heat/nvector_threads.hpp):
// element-by-element operations give SUNDIALS' serial bits; chunked sums the same bits on any
// number of threads; a pd_heat run with either setting, on 1 and 2 threads.
#include <catch2/catch.hpp>
#include <nvector/nvector_serial.h>
#include <omp.h>
#include <sundials/sundials_context.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "nvector_threads.hpp"
#include "pd_heat_fixture.hpp"

using namespace pd_heat_test;
namespace nvt = peritherm::plugins::nvthreads;

namespace {
// Vectors of one context: `plain` with SUNDIALS' serial operations, `thr` with the threaded ones
struct Vecs {
  SUNContext ctx = nullptr;
  std::vector<N_Vector> plain, thr;
  long n;
  Vecs(long n_, int count, nvt::Sums sums) : n(n_) {
    REQUIRE(SUNContext_Create(nullptr, &ctx) == 0);
    N_Vector proto = N_VNew_Serial(n, ctx);
    nvt::use_threaded_ops(proto, sums);
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> U(-2, 2);
    for (int k = 0; k < count; ++k) {
      plain.push_back(N_VNew_Serial(n, ctx));
      thr.push_back(N_VClone(proto));  // a clone carries the threaded table, as CVODE's vectors do
      for (long i = 0; i < n; ++i) NV_Ith_S(plain[k], i) = NV_Ith_S(thr[k], i) = U(rng);
    }
    N_VDestroy(proto);
  }
  ~Vecs() {
    for (auto v : plain) N_VDestroy(v);
    for (auto v : thr) N_VDestroy(v);
    SUNContext_Free(&ctx);
  }
  bool same(int k) const {
    for (long i = 0; i < n; ++i)
      if (std::memcmp(&NV_Ith_S(plain[k], i), &NV_Ith_S(thr[k], i), sizeof(double)) != 0) return false;
    return true;
  }
};

struct Threads {
  int before = omp_get_max_threads();
  explicit Threads(int t) { omp_set_num_threads(t); }
  ~Threads() { omp_set_num_threads(before); }
};
}  // namespace

TEST_CASE("pd_heat vectors: element-by-element operations on threads give SUNDIALS' serial bits",
          "[pd_heat][vector_threads]") {
  // 100,003 elements (above kMinThreaded; parts of unequal length), 2 and 3 threads; every
  // branch of N_VLinearSum_Serial (in place on y or x, a = b, a = -b, +-1 coefficients, general),
  // the other element-by-element operations, max norm and min (order-free), the inverse test
  // with and without a zero
  for (int t : {2, 3}) {
    Threads th(t);
    Vecs v(100003, 4, nvt::Sums::Serial);
    auto P = v.plain, T = v.thr;
    struct Case { double a, b; int z; };  // z: 1 = in place on y, 0 = on x, 2 = another vector
    for (Case c : {Case{0.7, 1.0, 1}, Case{1.0, -0.3, 0}, Case{1.0, 1.0, 2}, Case{1.0, -1.0, 2}, Case{-1.0, 1.0, 2},
                   Case{0.25, 1.0, 2}, Case{-1.0, 0.4, 2}, Case{0.6, 0.6, 2}, Case{0.6, -0.6, 2}, Case{0.3, -1.7, 2}}) {
      N_VLinearSum(c.a, P[0], c.b, P[1], P[c.z == 2 ? 2 : c.z]);
      N_VLinearSum(c.a, T[0], c.b, T[1], T[c.z == 2 ? 2 : c.z]);
      CHECK(v.same(c.z == 2 ? 2 : c.z));
    }
    N_VProd(P[0], P[1], P[2]), N_VProd(T[0], T[1], T[2]);
    CHECK(v.same(2));
    N_VDiv(P[0], P[1], P[3]), N_VDiv(T[0], T[1], T[3]);
    CHECK(v.same(3));
    N_VScale(-0.37, P[3], P[2]), N_VScale(-0.37, T[3], T[2]);
    CHECK(v.same(2));
    N_VScale(1.9, P[2], P[2]), N_VScale(1.9, T[2], T[2]);  // in place
    CHECK(v.same(2));
    N_VAbs(P[2], P[3]), N_VAbs(T[2], T[3]);
    CHECK(v.same(3));
    N_VInv(P[3], P[1]), N_VInv(T[3], T[1]);
    CHECK(v.same(1));
    N_VAddConst(P[1], 0.125, P[1]), N_VAddConst(T[1], 0.125, T[1]);
    CHECK(v.same(1));
    N_VCompare(0.5, P[0], P[2]), N_VCompare(0.5, T[0], T[2]);
    CHECK(v.same(2));
    N_VConst(2.5, P[2]), N_VConst(2.5, T[2]);
    CHECK(v.same(2));
    CHECK(N_VMaxNorm(P[0]) == N_VMaxNorm(T[0]));
    CHECK(N_VMin(P[0]) == N_VMin(T[0]));
    CHECK(N_VInvTest(P[3], P[1]) == N_VInvTest(T[3], T[1]));
    CHECK(v.same(1));
    NV_Ith_S(P[3], 77777) = NV_Ith_S(T[3], 77777) = 0.0;  // a zero in the last thread's part
    CHECK(N_VInvTest(P[3], P[1]) == SUNFALSE);
    CHECK(N_VInvTest(T[3], T[1]) == SUNFALSE);
    // the sums stay serial with Sums::Serial: the same bits
    CHECK(N_VDotProd(P[0], P[1]) == N_VDotProd(T[0], T[1]));
    CHECK(N_VWrmsNorm(P[0], P[1]) == N_VWrmsNorm(T[0], T[1]));
  }
}

TEST_CASE("pd_heat vectors: chunked sums give the same bits on 1, 2 and 3 threads, near the serial sum",
          "[pd_heat][vector_threads]") {
  // The chunks (4096 elements) are fixed, so the threads change who sums a chunk, not the sum.
  // Against the serial left-to-right sum: 1e-12 relative (about 1e5 additions of terms of one
  // sign or mixed: the rounding of either order is below n * eps * sum|terms| = 2e-11 relative
  // to sum|terms| in the worst case; these random sums sit far below it)
  std::vector<double> dot, wrms, l1, wl2, mask;
  double serial_dot = 0, serial_wrms = 0, serial_l1 = 0;
  for (int t : {1, 2, 3}) {
    Threads th(t);
    Vecs v(100003, 3, nvt::Sums::Chunked);
    auto P = v.plain, T = v.thr;
    for (long i = 0; i < v.n; ++i) NV_Ith_S(P[2], i) = NV_Ith_S(T[2], i) = (i % 3 == 0) ? -1.0 : 1.0;  // mask
    dot.push_back(N_VDotProd(T[0], T[1]));
    wrms.push_back(N_VWrmsNorm(T[0], T[1]));
    l1.push_back(N_VL1Norm(T[0]));
    wl2.push_back(N_VWL2Norm(T[0], T[1]));
    mask.push_back(N_VWrmsNormMask(T[0], T[1], T[2]));
    serial_dot = N_VDotProd(P[0], P[1]);
    serial_wrms = N_VWrmsNorm(P[0], P[1]);
    serial_l1 = N_VL1Norm(P[0]);
  }
  for (std::size_t k = 1; k < dot.size(); ++k) {
    CHECK(dot[k] == dot[0]);
    CHECK(wrms[k] == wrms[0]);
    CHECK(l1[k] == l1[0]);
    CHECK(wl2[k] == wl2[0]);
    CHECK(mask[k] == mask[0]);
  }
  CHECK(std::abs(dot[0] - serial_dot) <= 1e-12 * std::abs(serial_dot) + 1e-12);
  CHECK(std::abs(wrms[0] - serial_wrms) <= 1e-12 * serial_wrms);
  CHECK(std::abs(l1[0] - serial_l1) <= 1e-12 * serial_l1);
  CHECK(wl2[0] == Approx(std::sqrt(wrms[0] * wrms[0] * 100003)).epsilon(1e-12));
  CHECK(mask[0] < wrms[0]);  // a third of the terms masked out
}

TEST_CASE("pd_heat vector_sums: serial and chunked runs on 1 and 2 threads", "[pd_heat][vector_threads]") {
  // A 40 x 40 mm plate, delta 0.6 mm, m = 3 (40,000 nodes: above kMinThreaded, so the vector
  // operations run on the threads), quenched for 6 steps. Serial sums: the same temperatures bit
  // for bit on 1 and 2 threads (element-by-element operations and the rhs keep the serial bits).
  // Chunked sums: the same bits on 1 and 2 threads, and within CVODE's own tolerance of the serial
  // run (rtol 1e-6 x 428 K + atol 1e-4 K = 5.3e-4 K: the sums' rounding may move a step size).
  const char* quench =
      "{bath: convective, gap_mode: convective, oven: prescribed, h_water: 2000, thickness: 1.0e-3, gap: 2.0e-3";
  auto run = [&](const char* sums, int threads) {
    Threads th(threads);
    HeatCase c(40e-3, 40e-3, 0.0, 0.6e-3, 3, std::string(quench) + ", vector_sums: " + sums + "}", 0.5e-3, 10e-3,
               0.05e-3);
    REQUIRE(c.grid.size() >= static_cast<std::size_t>(nvt::kMinThreaded));
    std::vector<double> T(c.grid.size());
    for (int k = 0; k <= 6; ++k) {
      StepInfo st;
      st.step = k, st.front = c.front.at(k), st.time = c.front.time_at(k);
      c.heat->evaluate(st, T);
    }
    return T;
  };
  const auto s1 = run("serial", 1), s2 = run("serial", 2), c1 = run("chunked", 1), c2 = run("chunked", 2);
  CHECK(s1 == s2);
  CHECK(c1 == c2);
  double worst = 0, spread = 0;
  for (std::size_t i = 0; i < s1.size(); ++i) {
    worst = std::max(worst, std::abs(s1[i] - c1[i]));
    spread = std::max(spread, std::abs(s1[i] - s1[0]));
  }
  std::printf("vector_sums chunked against serial: max |dT| = %.3g K (temperature spread %.3g K)\n", worst, spread);
  CHECK(worst <= 5.3e-4);
  CHECK(spread > 1.0);  // the quench did cool the plate: the comparison is not of a uniform field
}

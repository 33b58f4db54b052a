// bench_cuda: the CUDA force pass, one NCG iteration and one linear_pcg iteration (block_jacobi, gmg) on a paper-scale grid
// (issue 7; docs/performance.md, "CUDA backend").
//   bench_cuda [--nx 900 --ny 450] [--small 450 150] [--reps 200] [--iters 200] [--threads T] [--no-cpu]
// Each force pass is timed with 1, 2 and 4 threads per node (G; * marks the
// auto choice); the second (small) grid has the Fig. 5c deck's node count.
// Environment: BENCH_NO_CPU=1 skips the CPU reference pass (as --no-cpu);
// BENCH_THREADS=T limits its OpenMP threads (as --threads; 0 = OpenMP default,
// i.e. every core the process sees, which may exceed a container's CPU quota).
// Each phase is printed (and flushed) before it starts, with the elapsed time,
// and the NCG solves log their progress every 10 s: a slow phase shows where.
// Grid: delta = 0.2 mm, m = 6 (136 offsets, 108 force-carrying), dx = delta/6,
// 30 mm x 15 mm = 900 x 450 = 405,000 nodes, intact plate with a notch, a
// quench-like temperature field, nothing fixed (every node does its bonds).
//
// Compute floor: the FP64 bond body of the default kernel is 18 FP64
// instructions (counted in the PTX of force_kernel<0,*>, one bond:
// 2 sub (eta), 3 add (xi + eta, phi_i + phi_j), 6 mul, 7 fma; all issue on
// the FP64 pipe, 64 lanes per SM per clock on H100) plus 1 MUFU.RSQ64H on the
// 16-lane XU pipe (1/16 < 18/64: not the limit). Floor time =
//   bonds * 18 / (SMs * 64 * clock).
// H100 SXM: 132 SMs * 64 * 1.98 GHz = 16.7e12 FP64 instr/s -> 1.08 ns per
// 1000 bonds; 43.7e6 bonds -> 47 us. The ieee variant adds IEEE sqrt and
// division (about 7 + 9 FP64 instructions in their usual Newton sequences):
// ~34 instructions per bond (estimate). FP32: 2 DADD (FP64 pipe), 2 F2F.F64
// conversions and 2 MUFU (rsqrt, rcp) on the 16-lane pipes, ~16 FP32 ops on
// 128 lanes: floor = bonds * max(2/64, (2+2)/16, 16/128) / (SMs * clock),
// i.e. 4/16 = 0.25 clock per bond per SM (conversions/MUFU bound).
#include <cuda_runtime.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "core/log.hpp"
#include "cuda/pmb_cuda.hpp"
#include "cuda/pmb_cuda_impl.cuh"
#include "grid/grid.hpp"
#include "ncg_solver.hpp"
#include "pmb_model.hpp"

using namespace peritherm;
using pmb::cuda::Arithmetic;

struct Row {
  std::string what;
  double us = 0, bonds_per_s = 0, floor_us = 0, ratio = 0;
};

namespace {
const auto g_start = std::chrono::steady_clock::now();
// "[  12.3 s] what ..." before a phase starts, flushed at once.
void phase(const std::string& what) {
  const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - g_start).count();
  std::printf("[%7.1f s] %s ...\n", t, what.c_str());
  std::fflush(stdout);
}
bool env_on(const char* name) {
  const char* v = std::getenv(name);
  return v && *v && std::strcmp(v, "0") != 0;
}
}  // namespace

int run(int argc, char** argv);

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // line-buffered even into a pipe (tee)
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::printf("bench_cuda: error: %s\n", e.what());
    std::fflush(stdout);
    return 1;
  }
}

int run(int argc, char** argv) {
  int nx = 900, ny = 450, reps = 200, iters = 200;
  int small_nx = 450, small_ny = 150;  // the Fig. 5c grid's size (67,500 nodes); --small 0 0 skips it
  int threads = 0;
  bool no_cpu = env_on("BENCH_NO_CPU");
  if (const char* t = std::getenv("BENCH_THREADS")) threads = std::atoi(t);
  for (int i = 1; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (!std::strcmp(argv[i], "--no-cpu")) no_cpu = true;
    else if (has_value && !std::strcmp(argv[i], "--nx")) nx = std::atoi(argv[++i]);
    else if (has_value && !std::strcmp(argv[i], "--ny")) ny = std::atoi(argv[++i]);
    else if (i + 2 < argc && !std::strcmp(argv[i], "--small")) small_nx = std::atoi(argv[++i]), small_ny = std::atoi(argv[++i]);
    else if (has_value && !std::strcmp(argv[i], "--reps")) reps = std::atoi(argv[++i]);
    else if (has_value && !std::strcmp(argv[i], "--iters")) iters = std::atoi(argv[++i]);
    else if (has_value && !std::strcmp(argv[i], "--threads")) threads = std::atoi(argv[++i]);
    else {
      std::printf("bench_cuda: unknown or incomplete argument '%s'\n", argv[i]);
      return 2;
    }
  }
  if (nx < 16 || ny < 16 || reps < 1 || iters < 1) {
    std::printf("bench_cuda: need --nx, --ny >= 16 and --reps, --iters >= 1\n");
    return 2;
  }
  Log log(Log::Verbose, stdout);  // NCG warnings and its 10 s progress lines
  phase("looking for a CUDA device");
  std::string why;
  if (!pmb::cuda::device_available(&why)) {
    std::printf("bench_cuda: no CUDA device (%s)\n", why.c_str());
    return 2;
  }
  int dev = 0, sms = 0, clock_khz = 0;
  cudaGetDevice(&dev);
  cudaDeviceGetAttribute(&sms, cudaDevAttrMultiProcessorCount, dev);
  if (cudaDeviceGetAttribute(&clock_khz, cudaDevAttrClockRate, dev) != cudaSuccess || clock_khz <= 0) {
    cudaGetLastError();
    clock_khz = 1980000;  // H100 SXM boost
  }
  const double clock = clock_khz * 1e3;
  std::printf("device: %s, clock %.0f MHz\n", pmb::cuda::device_name().c_str(), clock / 1e6);

  std::vector<Row> rows;
  const double fp64_lane_rate = double(sms) * 64 * clock;  // FP64 instr/s
  // One grid: force passes for every arithmetic and threads-per-node G, and
  // (full) one NCG iteration per arithmetic with the auto G.
  auto bench_grid = [&](int gx, int gy, bool full) {
    phase("building the grid " + std::to_string(gx) + " x " + std::to_string(gy) + ", stencil and bonds");
    const double delta = 0.2e-3;
    const int m = 6;
    const double dx = delta / m;
    Grid g = Grid::rectangle(gx * dx, gy * dx, dx, 0.0, -0.5 * gy * dx);
    Stencil st = Stencil::build(delta, m);
    Material mat;
    BondState bonds(g, st);
    cut_bonds_crossing(g, st, bonds, 0.0, 0.0, 2e-3, 0.0);
    const std::size_t N = g.size();
    std::vector<double> T(N);
    const double T_ref = 573.15;
    for (std::size_t n = 0; n < N; ++n)
      T[n] = T_ref - 250.0 * 0.5 * (1 - std::tanh((g.xn(n) - 5e-3) / 1e-3));
    std::vector<std::uint8_t> fixed(N, 0);

    pmb::PmbModel cpu(g, st, mat, threads);
    cpu.prepare(T, bonds, fixed, T_ref);
    const double nbonds = double(cpu.active_bond_count());
    std::printf("grid %d x %d = %zu nodes, %d offsets (%d force-carrying), %.4g intact force bonds\n", gx, gy, N,
                st.size(), st.force_count, nbonds);
    const std::string tag = " [" + std::to_string(N) + " nodes]";
    std::vector<double> u(2 * N), d(2 * N), F(2 * N);
    cpu.thermal_expansion_guess(u);
    for (std::size_t i = 0; i < 2 * N; ++i) d[i] = std::sin(0.37 * double(i));

    // CPU reference on this host, for scale
    if (!full || no_cpu) {
      phase("CPU reference pass skipped");
    } else {
      phase("CPU reference: 6 force passes, OpenMP, " +
            (threads > 0 ? std::to_string(threads) + " threads" : std::string("OpenMP default threads")));
      cpu.force(u, F);
      const int r = 5;
      auto t0 = std::chrono::steady_clock::now();
      for (int i = 0; i < r; ++i) cpu.force(u, F);
      const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / r;
      rows.push_back({"force pass, CPU OpenMP (host)" + tag, us, nbonds / (us * 1e-6), 0, 0});
    }

    for (Arithmetic a : {Arithmetic::Fp64, Arithmetic::Fp64Ieee, Arithmetic::Fp32}) {
      if (!full && a == Arithmetic::Fp64Ieee) continue;
      const std::string an = pmb::cuda::arithmetic_name(a);
      phase(an + ": model set-up and upload");
      pmb::cuda::CudaPmbModel gm(g, st, mat, a);
      gm.prepare(T, bonds, fixed, T_ref);
      auto& I = gm.impl();
      // device vectors owned by the backend's RAII buffer (freed at the end of the scope)
      const auto bu = pmb::cuda::Buffer<double>::from_host(u.data(), 2 * N);
      const auto bd = pmb::cuda::Buffer<double>::from_host(d.data(), 2 * N);
      const pmb::cuda::Buffer<double> bF(2 * N);
      double *du = bu.get(), *dd = bd.get(), *dF = bF.get();
      double floor_s = 0;
      if (a == Arithmetic::Fp64) floor_s = nbonds * 18 / fp64_lane_rate;
      if (a == Arithmetic::Fp64Ieee) floor_s = nbonds * 34 / fp64_lane_rate;
      if (a == Arithmetic::Fp32) floor_s = nbonds * (4.0 / 16.0) / (double(sms) * clock);
      double force_dot_us = 0;  // force + F.d with the auto G (for the NCG share)
      const int g_auto = I.auto_group();
      for (int G : {1, 2, 4}) {
        if (a == Arithmetic::Fp64Ieee && G > 1) continue;
        I.set_group(G);
        for (auto mode : {pmb::cuda::kNoDot, pmb::cuda::kDotD}) {
          const std::string what = std::string("force pass ") + an + (mode == pmb::cuda::kDotD ? " + F.d" : "") +
                                   " G=" + std::to_string(G) + (G == g_auto ? "*" : "");
          phase(an + ": " + std::to_string(reps) + " force passes" + (mode == pmb::cuda::kDotD ? " + F.d" : "") +
                ", " + std::to_string(G) + " thread(s) per node");
          for (int i = 0; i < 10; ++i) I.launch_force(du, dF, dd, mode, pmb::cuda::kStore);
          cudaEvent_t e0, e1;
          PT_CUDA(cudaEventCreate(&e0));
          PT_CUDA(cudaEventCreate(&e1));
          PT_CUDA(cudaEventRecord(e0, I.stream));
          for (int i = 0; i < reps; ++i) I.launch_force(du, dF, dd, mode, pmb::cuda::kStore);
          PT_CUDA(cudaEventRecord(e1, I.stream));
          PT_CUDA(cudaEventSynchronize(e1));
          float ms = 0;
          PT_CUDA(cudaEventElapsedTime(&ms, e0, e1));
          const double us = 1e3 * ms / reps;
          rows.push_back({what + tag, us, nbonds / (us * 1e-6), floor_s * 1e6, us / (floor_s * 1e6)});
          if (mode == pmb::cuda::kDotD && G == g_auto) force_dot_us = us;
          cudaEventDestroy(e0), cudaEventDestroy(e1);
        }
      }
      I.set_group(g_auto);

      // one NCG iteration: a solve that cannot converge, capped at `iters` iterations
      pmb::NcgOptions o;
      o.eps_cg = 1e-30;
      o.max_iterations = iters;
      o.stop_on_failure = false;
      pmb::cuda::CudaNcgSolver ncg(o);
      std::vector<double> uu = u;
      {
        phase(an + ": NCG warm-up (5 iterations)");
        pmb::NcgOptions w = o;
        w.max_iterations = 5;
        pmb::cuda::CudaNcgSolver warm(w);
        std::vector<double> tmp = u;
        warm.solve(gm, tmp, 0, &log);
      }
      phase(an + ": NCG, " + std::to_string(iters) + " iterations, G=" + std::to_string(g_auto));
      auto rep = ncg.solve(gm, uu, 0, &log);
      const double it_us = 1e6 * rep.seconds / double(std::max(1L, rep.iterations));
      const double per_it = double(rep.force_evaluations) / double(std::max(1L, rep.iterations));
      rows.push_back({std::string("NCG iteration ") + an + " G=" + std::to_string(g_auto) + tag, it_us, 0, 0, 0});
      std::printf("NCG %s%s: %ld iterations, %.2f force passes/iteration, %ld host syncs, %.1f us/iteration, "
                  "outside the force passes: %.1f %% (status %s)\n",
                  an.c_str(), tag.c_str(), rep.iterations, per_it, ncg.host_syncs(), it_us,
                  100.0 * (1.0 - per_it * force_dot_us / it_us), rep.status.c_str());
      if (a != Arithmetic::Fp64) continue;
      // one iteration of the GPU linear_pcg (block_jacobi): a PCG capped at
      // `iters` iterations (one correction, no fallback), its set-up and one
      // force pass included in the time
      pmb::cuda::CudaPcgOptions po;
      po.eps_cg = 1e-30;
      po.max_linear_iterations = iters;
      po.max_corrections = 1;
      po.fallback_ncg = false;
      po.stop_on_failure = false;
      for (int pass = 0; pass < 2; ++pass) {  // warm-up, then timed
        phase(std::string("linear_pcg (block_jacobi), ") + std::to_string(iters) + " PCG iterations" +
              (pass == 0 ? " (warm-up)" : ""));
        pmb::cuda::CudaLinearPcgSolver pcg(po);
        std::vector<double> up = u;
        Log quiet(Log::Quiet);
        auto pr = pcg.solve(gm, up, 0, &quiet);
        if (pass == 0) continue;
        const double pit = 1e6 * pr.seconds / double(std::max(1L, pr.iterations));
        rows.push_back({std::string("linear_pcg iteration (block_jacobi) G=") + std::to_string(g_auto) + tag, pit, 0, 0, 0});
        std::printf("linear_pcg%s: %ld PCG iterations, %ld host syncs, %.1f us/iteration (status %s)\n", tag.c_str(),
                    pr.iterations, pcg.host_syncs(), pit, pr.status.c_str());
      }
      // The GPU multigrid (preconditioner gmg, V-cycle, the deck defaults): the
      // right sixth of the plate fixed (as a quench deck's inactive region: K
      // positive definite). (1) a real solve (eps_cg 5e-5, the polish's
      // corrections): PCG iterations per PCG solve and the setup (a first build
      // of the hierarchy, then a rebuild); (2) a capped solve of `iters`
      // iterations: us per iteration (the cycle included).
      {
        std::vector<std::uint8_t> fixed_r(N, 0);
        for (std::size_t n = 0; n < N; ++n) fixed_r[n] = g.xn(n) > 5.0 / 6.0 * gx * dx;
        gm.prepare(T, bonds, fixed_r, T_ref);
        pmb::cuda::CudaPcgOptions mo;
        mo.preconditioner = pmb::cuda::CudaPcgOptions::Gmg;
        mo.fallback_ncg = false;
        mo.stop_on_failure = false;
        Log quiet(Log::Quiet);
        for (int pass = 0; pass < 2; ++pass) {  // warm-up (first build), then timed
          phase(std::string("linear_pcg (gmg), eps_cg 5e-5") + (pass == 0 ? " (warm-up)" : ""));
          pmb::cuda::CudaLinearPcgSolver pcg(mo);
          std::vector<double> up = u;
          for (std::size_t n = 0; n < N; ++n)
            if (fixed_r[n]) up[n] = up[n + N] = 0;
          auto pr = pcg.solve(gm, up, 0, &quiet);
          if (pass == 0) continue;
          const auto stats = pcg.statistics();
          const double solves = std::max(1.0, stats.at("linear_pcg_solves"));
          const double setup_ms = 1e3 * stats.at("linear_precond_seconds");
          rows.push_back({"linear_pcg gmg: setup (build), us" + tag, 1e3 * setup_ms, 0, 0, 0});
          std::printf("linear_pcg gmg%s: %s, %ld PCG iterations in %.0f PCG solves = %.1f per solve, %.0f levels, "
                      "setup %.2f ms, solve %.1f ms\n",
                      tag.c_str(), pr.status.c_str(), pr.iterations, solves, double(pr.iterations) / solves,
                      stats.at("gmg_levels"), setup_ms, 1e3 * pr.seconds);
          rows.push_back({"linear_pcg gmg: PCG iterations per solve (not us)" + tag, double(pr.iterations) / solves, 0,
                          0, 0});
        }
        mo.eps_cg = 1e-30;
        mo.max_linear_iterations = std::max(1, iters / 4);
        mo.max_corrections = 1;
        phase("linear_pcg (gmg), " + std::to_string(mo.max_linear_iterations) + " PCG iterations");
        pmb::cuda::CudaLinearPcgSolver pcg(mo);
        std::vector<double> up = u;
        for (std::size_t n = 0; n < N; ++n)
          if (fixed_r[n]) up[n] = up[n + N] = 0;
        auto pr = pcg.solve(gm, up, 0, &quiet);
        const double setup_s = pcg.statistics().at("linear_precond_seconds");
        const double pit = 1e6 * (pr.seconds - setup_s) / double(std::max(1L, pr.iterations));
        rows.push_back({"linear_pcg iteration (gmg V) G=" + std::to_string(g_auto) + tag, pit, 0, 0, 0});
        std::printf("linear_pcg gmg%s: %ld PCG iterations, %.1f us/iteration without the setup (%.2f ms), status %s\n",
                    tag.c_str(), pr.iterations, pit, 1e3 * setup_s, pr.status.c_str());
        gm.prepare(T, bonds, fixed, T_ref);
      }
    }
  };
  bench_grid(nx, ny, true);
  if (small_nx > 0) bench_grid(small_nx, small_ny, false);

  phase("done");
  std::printf("\n%-52s %12s %14s %12s %10s\n", "what", "time (us)", "bonds/s", "floor (us)", "ratio");
  for (const auto& r : rows) {
    if (r.bonds_per_s > 0)
      std::printf("%-52s %12.1f %14.4g %12.1f %10.2f\n", r.what.c_str(), r.us, r.bonds_per_s, r.floor_us, r.ratio);
    else
      std::printf("%-52s %12.1f %14s %12s %10s\n", r.what.c_str(), r.us, "-", "-", "-");
  }
  return 0;
}

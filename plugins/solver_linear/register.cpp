// Registration of the solver `linear_pcg` (issue 9, item 2): the PMB bond
// force linearised about the reference configuration, solved by a
// preconditioned CG, polished with the true force until Eq. 13b holds.
// execution.backend = cuda with preconditioner gmg / none / jacobi / block_jacobi
// runs the whole solve on the GPU (mechanics_pmb/cuda/pcg_cuda.cu, always
// matrix-free); ic and amg, and polish: false, keep the CPU solver, which then
// calls the GPU force pass through the model's host-vector API.
#include "core/log.hpp"
#include "core/registry.hpp"
#include "core/schema.hpp"
#include "linear_pcg.hpp"
#ifdef PERITHERM_HAVE_CUDA
#include "cuda/pmb_cuda.hpp"
#endif

namespace peritherm::plugins {

void register_solver_linear(Registry& reg) {
  reg.add_solver(linear::linear_pcg_schema(), [](const Params& p, const Setup& s) -> std::unique_ptr<Solver> {
    auto cpu = std::make_unique<linear::LinearPcgSolver>(p, s);  // parses and checks the options
#ifdef PERITHERM_HAVE_CUDA
    if (s.backend == "cuda") {
      const linear::LinearPcgOptions& o = cpu->options();
      const bool gpu_precond = o.preconditioner == linear::Precond::None ||
                               o.preconditioner == linear::Precond::Jacobi ||
                               o.preconditioner == linear::Precond::BlockJacobi ||
                               o.preconditioner == linear::Precond::Gmg;
      if (gpu_precond && o.polish) {
        pmb::cuda::CudaPcgOptions g;
        g.eps_cg = o.eps_cg;
        g.linear_rtol = o.linear_rtol;
        g.preconditioner = o.preconditioner == linear::Precond::None     ? pmb::cuda::CudaPcgOptions::None
                           : o.preconditioner == linear::Precond::Jacobi ? pmb::cuda::CudaPcgOptions::Jacobi
                           : o.preconditioner == linear::Precond::Gmg    ? pmb::cuda::CudaPcgOptions::Gmg
                                                                         : pmb::cuda::CudaPcgOptions::BlockJacobi;
        g.gmg_aggregate = o.gmg_aggregate, g.gmg_smoothing = o.gmg_smoothing, g.gmg_cycle = o.gmg_cycle;
        g.gmg_coarse = o.gmg_coarse, g.gmg_lag = o.gmg_lag, g.gmg_omega = o.gmg_omega;
        g.gmg_scale = o.gmg_scale, g.gmg_tail = o.gmg_tail;
        g.max_linear_iterations = o.max_linear_iterations;
        g.max_corrections = o.max_corrections;
        g.backtrack = o.backtrack;
        g.fallback_ncg = o.fallback_ncg;
        g.stop_on_failure = o.stop_on_failure;
        g.resume_rebuilds = cpu->resume_rebuilds();  // the same options, the same answer (gmg_lag)
        s.log.info("solver.linear_pcg: on the GPU (matrix-free K, " + p.string("preconditioner") + ")");
        return std::make_unique<pmb::cuda::CudaLinearPcgSolver>(g);
      }
      s.log.warn("solver.linear_pcg: " +
                 std::string(o.polish ? "preconditioner " + p.string("preconditioner") : std::string("polish: false")) +
                 " runs on the CPU (only gmg / none / jacobi / block_jacobi with polish run on the GPU); the force "
                 "passes run on the GPU");
    }
#endif
    return cpu;
  });
}

}  // namespace peritherm::plugins

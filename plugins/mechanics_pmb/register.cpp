// Registration of the mechanics `pmb` and the solver `ncg`.
// execution.backend = cuda selects the CUDA implementations (cuda/, issue 7)
// of the same physics; the CPU (OpenMP) kernel is the reference.
#include "core/error.hpp"
#include "core/registry.hpp"
#include "core/schema.hpp"
#include "ncg_solver.hpp"
#include "pmb_model.hpp"
#ifdef PERITHERM_HAVE_CUDA
#include "cuda/pmb_cuda.hpp"
#endif

namespace peritherm::plugins {

namespace {
[[noreturn, maybe_unused]] void no_cuda_build(const Params& p, const char* what) {
  (void)what;
  p.error("type", std::string("execution.backend is cuda, but this build has no CUDA backend (") + what +
                      "; rebuild with -DPERITHERM_ENABLE_CUDA=ON and nvcc)");
}
}  // namespace

void register_mechanics_pmb(Registry& reg) {
  Schema pmb = pmb::pmb_schema();
  pmb.add_choice("cuda_fp64", "fast", {"fast", "ieee"},
                 "cuda backend, execution.precision fp64: fast (fused multiply-adds, refined hardware "
                 "1/sqrt) or ieee (the CPU kernel's operations one by one: bit-identical bond forces)");
  pmb.add_choice("cuda_threads_per_node", "auto", {"auto", "1", "2", "4"},
                 "cuda backend: threads per node of the force pass (they split the node's bonds); auto: 2 "
                 "(the fastest measured, docs/performance.md), 1 with cuda_fp64 ieee (which allows "
                 "only 1)");
  reg.add_mechanics(pmb, [](const Params& p, const Setup& s) -> std::unique_ptr<MechanicsModel> {
    if (s.backend == "cuda") {
#ifdef PERITHERM_HAVE_CUDA
      return std::make_unique<pmb::cuda::CudaPmbModel>(p, s);
#else
      no_cuda_build(p, "mechanics pmb");
#endif
    }
    return std::make_unique<pmb::PmbModel>(p, s);
  });
  reg.add_solver(pmb::ncg_schema(), [](const Params& p, const Setup& s) -> std::unique_ptr<Solver> {
    if (s.backend == "cuda") {
#ifdef PERITHERM_HAVE_CUDA
      return std::make_unique<pmb::cuda::CudaNcgSolver>(p, s);
#else
      no_cuda_build(p, "solver ncg");
#endif
    }
    return std::make_unique<pmb::NcgSolver>(p, s);
  });
}

}  // namespace peritherm::plugins

// weak_nodes: breaks the remaining bonds of a node that hangs on a
// near-mechanism (not in the paper; docs/failure.md, law::weak_node).
#include <vector>

#include "core/error.hpp"
#include "failure_criteria.hpp"

namespace peritherm::failure {

Schema WeakNodes::schema() {
  Schema s("weak_nodes",
           "not in the paper: break every bond of a node whose intact bonds leave it, with its "
           "neighbours held, a smallest stiffness below min_stiffness_ratio times an intact node's "
           "(bonds nearly along one line: a near-mechanism on which the solvers crawl)");
  s.add_bool("enabled", true, "apply this criterion");
  s.add_real("min_stiffness_ratio", 0.01, Dimension::None,
             "lambda_min of the node's bond stiffness K_i = sum g vf / |xi| e e^T over its intact "
             "bonds, against an intact interior node's; a straight edge has 0.5, a corner 0.22 (m = 6) to 0.30 (m = 3)")
      .range(0.0, 0.2, true, false);
  return s;
}

WeakNodes::WeakNodes(const Params& p, const Setup&)
    : enabled_(p.boolean("enabled")), ratio_(p.real("min_stiffness_ratio")) {}

std::size_t WeakNodes::apply(const FailureView& st, BondBreaker& breaker) {
  if (!enabled_) return 0;
  std::vector<std::uint8_t> weak;
  if (weak_node_flags(st.stencil, breaker.bonds(), st.grid.size(), ratio_, &weak) == 0) return 0;
  return decide_then_break(st.grid, st.stencil, breaker,
                           [&](std::size_t n, std::size_t nb, int) { return weak[n] || weak[nb]; });
}

std::unique_ptr<DeviceFailure> WeakNodes::device_failure(const Setup& setup) const {
#ifdef PERITHERM_HAVE_CUDA
  if (setup.backend == "cuda") return cuda::make_weak_nodes(*this, setup);
#endif
  (void)setup;
  return nullptr;
}

}  // namespace peritherm::failure

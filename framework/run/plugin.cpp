#include "core/format.hpp"
#include "run/plugin.hpp"

#include <sstream>
#include <iomanip>

#include "core/error.hpp"

namespace peritherm {

void Fields::resize(std::size_t n) {
  u.assign(2 * n, 0.0);
  u_prev.assign(2 * n, 0.0);
  velocity.assign(2 * n, 0.0);
  T.assign(n, 0.0);
  damage.assign(n, 0.0);
  fixed.assign(n, 0);
}

double MechanicsModel::force_dot(std::span<const double> u, std::span<const double> d,
                                 std::span<double> F) {
  force(u, F);
  double s = 0;
  for (std::size_t i = 0; i < F.size(); ++i) s += F[i] * d[i];
  return s;
}

Summary::Item* Summary::find(const std::string& key) {
  for (auto& [k, v] : items_)
    if (k == key) return &v;
  return nullptr;
}
static std::string num(double v) { return format_g(v, 12); }
void Summary::set(const std::string& key, double v) {
  Item it{std::isfinite(v) ? num(v) : std::string(".nan"), true, v};
  if (auto* p = find(key)) *p = it; else items_.emplace_back(key, it);
}
void Summary::set(const std::string& key, long long v) {
  Item it{std::to_string(v), true, double(v)};
  if (auto* p = find(key)) *p = it; else items_.emplace_back(key, it);
}
void Summary::set(const std::string& key, const std::string& v) {
  Item it{"\"" + v + "\"", false, 0};
  if (auto* p = find(key)) *p = it; else items_.emplace_back(key, it);
}
void Summary::set(const std::string& key, const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v[i]);
  Item it{s + "]", false, 0};
  if (auto* p = find(key)) *p = it; else items_.emplace_back(key, it);
}
bool Summary::has(const std::string& key) const {
  for (auto& [k, v] : items_)
    if (k == key) return true;
  return false;
}
double Summary::number(const std::string& key) const {
  for (auto& [k, v] : items_)
    if (k == key) return v.number;
  throw RunError("summary has no key " + key);
}
std::string Summary::text(const std::string& key) const {
  for (auto& [k, v] : items_)
    if (k == key) return v.text;
  throw RunError("summary has no key " + key);
}
std::string Summary::yaml() const {
  // Flat dotted keys: readable by any YAML loader, and greppable.
  std::string s = "# Peritherm run summary (SI units)\n";
  for (auto& [k, v] : items_) s += k + ": " + v.text + "\n";
  return s;
}

}  // namespace peritherm

#include "core/error.hpp"

namespace peritherm {

std::string SourceMark::str() const {
  std::string s = file.empty() ? std::string("<input>") : file;
  if (line > 0) {
    s += ":" + std::to_string(line);
    if (column > 0) s += ":" + std::to_string(column);
  }
  return s;
}

std::string Diagnostic::str() const {
  std::string s = mark.str() + ": ";
  if (!path.empty()) s += path + ": ";
  return s + message;
}

void Diagnostics::add(SourceMark mark, std::string path, std::string message) {
  items_.push_back({std::move(mark), std::move(path), std::move(message)});
}

void Diagnostics::merge(const Diagnostics& other) {
  items_.insert(items_.end(), other.items_.begin(), other.items_.end());
}

void Diagnostics::raise() const { throw InputError(items_); }

static std::string join(const std::vector<Diagnostic>& items) {
  std::string s;
  for (const auto& d : items) {
    if (!s.empty()) s += "\n";
    s += d.str();
  }
  return s;
}

InputError::InputError(std::vector<Diagnostic> items)
    : std::runtime_error(join(items)), items_(std::move(items)) {}

InputError::InputError(SourceMark mark, std::string path, std::string message)
    : InputError(std::vector<Diagnostic>{{std::move(mark), std::move(path), std::move(message)}}) {}

}  // namespace peritherm

#pragma once
// Errors of Peritherm. Two kinds reach the user:
//  - InputError: the deck (or a file it names) is wrong. Carries every
//    diagnostic found, each with file:line:column and the key path. Exit 2.
//  - RunError: the run failed (solver divergence, NaN, I/O). Exit 1.
#include <stdexcept>
#include <string>
#include <vector>

namespace peritherm {

struct SourceMark {
  std::string file;  // deck file (or data file) name; empty if unknown
  int line = -1;     // 1-based; -1 if unknown
  int column = -1;   // 1-based
  std::string str() const;  // "file:line:col" (parts omitted when unknown)
};

struct Diagnostic {
  SourceMark mark;
  std::string path;     // key path in the deck, e.g. "solver.eps_cg"
  std::string message;  // what is wrong (and a did-you-mean when there is one)
  std::string str() const;
};

// A collector: every check appends; the caller throws once at the end.
class Diagnostics {
 public:
  void add(SourceMark mark, std::string path, std::string message);
  bool empty() const { return items_.empty(); }
  std::size_t size() const { return items_.size(); }
  const std::vector<Diagnostic>& items() const { return items_; }
  void merge(const Diagnostics& other);
  [[noreturn]] void raise() const;  // throws InputError with all items
  void raise_if_any() const {
    if (!empty()) raise();
  }

 private:
  std::vector<Diagnostic> items_;
};

class InputError : public std::runtime_error {
 public:
  explicit InputError(std::vector<Diagnostic> items);
  InputError(SourceMark mark, std::string path, std::string message);
  const std::vector<Diagnostic>& items() const { return items_; }

 private:
  std::vector<Diagnostic> items_;
};

class RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A parameter read that the schema does not allow: a key the schema does not
// declare (p.real("flor")) or a read of the wrong type (p.integer of a real).
// Thrown by Params; it is the reading code's error (usually a plugin's), and
// the kernel reports it naming the plugin and its library (exit 2).
class ParameterError : public RunError {
 public:
  ParameterError(std::string path, std::string message)
      : RunError(message), path_(std::move(path)) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// Always-on invariant check (like MFEM_VERIFY): a violated invariant is a bug
// or an impossible state; it throws RunError with the location.
#define PERITHERM_VERIFY(cond, msg)                                                  \
  do {                                                                               \
    if (!(cond))                                                                     \
      throw ::peritherm::RunError(std::string("internal check failed: ") + (msg) + \
                                  " (" #cond ") at " __FILE__ ":" +                  \
                                  std::to_string(__LINE__));                         \
  } while (0)

}  // namespace peritherm

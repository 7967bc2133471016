// A minimal test harness for the host unit tests (no framework to install).
#ifndef ROBOMAGELLAN_CHECK_H
#define ROBOMAGELLAN_CHECK_H

#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

namespace check {

struct Test {
  const char* name;
  std::function<void()> body;
};

inline std::vector<Test>& registry() {
  static std::vector<Test> tests;
  return tests;
}

inline int& failures() {
  static int count = 0;
  return count;
}

struct Register {
  Register(const char* name, std::function<void()> body) { registry().push_back({name, body}); }
};

inline void fail(const char* file, int line, const std::string& what) {
  std::fprintf(stderr, "%s:%d: check failed: %s\n", file, line, what.c_str());
  ++failures();
}

}  // namespace check

#define CHECK_CONCAT2(a, b) a##b
#define CHECK_CONCAT(a, b) CHECK_CONCAT2(a, b)
#define TEST(name)                                                    \
  static void name();                                                 \
  static check::Register CHECK_CONCAT(register_, name)(#name, name); \
  static void name()

#define CHECK(cond)                                             \
  do {                                                          \
    if (!(cond)) check::fail(__FILE__, __LINE__, #cond);        \
  } while (0)

#define CHECK_EQ(a, b)                                                                     \
  do {                                                                                     \
    const auto check_a = (a);                                                              \
    const auto check_b = (b);                                                              \
    if (!(check_a == check_b))                                                             \
      check::fail(__FILE__, __LINE__,                                                      \
                  std::string(#a " == " #b " (") + std::to_string(check_a) + " vs " +      \
                      std::to_string(check_b) + ")");                                      \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                              \
  do {                                                                                     \
    const double check_a = (a);                                                            \
    const double check_b = (b);                                                            \
    if (!(check_a - check_b <= (tol) && check_b - check_a <= (tol)))                       \
      check::fail(__FILE__, __LINE__,                                                      \
                  std::string(#a " ~ " #b " (") + std::to_string(check_a) + " vs " +       \
                      std::to_string(check_b) + ")");                                      \
  } while (0)

#endif  // ROBOMAGELLAN_CHECK_H

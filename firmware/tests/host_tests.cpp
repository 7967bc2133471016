// Host unit tests of the firmware's logic units (codec, RF logic, speed
// controller, sonar timing): g++ builds them with the same headers the
// sketches use. Run: build/host_tests firmware/tests/protocol_vectors.txt
#include <cstdio>

#include "check.h"

const char* g_vectors_path = nullptr;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s PROTOCOL_VECTORS_FILE\n", argv[0]);
    return 2;
  }
  g_vectors_path = argv[1];
  int failed_tests = 0;
  for (const auto& test : check::registry()) {
    const int before = check::failures();
    test.body();
    if (check::failures() != before) {
      std::fprintf(stderr, "FAIL %s\n", test.name);
      ++failed_tests;
    }
  }
  std::printf("%zu tests, %d failed\n", check::registry().size(), failed_tests);
  return failed_tests == 0 ? 0 : 1;
}

// Regenerates proto/vectors/frames/*.hex from golden_cases.cpp. Run it only when a message layout changes on
// purpose (and say so in the commit); the tests compare the codec against the files, not against this tool.
#include <fstream>
#include <iostream>

#include "golden_cases.hpp"

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "--help") {
    std::cout << "usage: proto_write_vectors   (rewrites " << RAMS_FRAME_VECTOR_DIR << "/*.hex)\n";
    return 0;
  }
  using namespace rams::proto;
  for (const golden::GoldenCase& golden : golden::goldenCases()) {
    const std::vector<uint8_t> bytes = rams::host::encodeFrame(golden.header, golden.message);
    std::ofstream(golden::vectorPath(golden.name)) << golden::formatHex(bytes, golden);
    std::cout << "wrote " << golden::vectorPath(golden.name) << " (" << bytes.size() << " bytes)\n";
  }
  return 0;
}

// rams_hex_to_corpus <hex dir> <out dir>: writes each golden vector as a binary seed file, plus one seed
// with all of them back to back (a stream of several frames).
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "hex_text.hpp"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: rams_hex_to_corpus <dir of .hex golden vectors> <corpus dir to write>\n";
    return 2;
  }
  namespace fs = std::filesystem;
  fs::create_directories(argv[2]);
  std::vector<uint8_t> all;
  int written = 0;
  for (const auto& entry : fs::directory_iterator(argv[1])) {
    if (entry.path().extension() != ".hex") continue;
    std::ifstream in(entry.path());
    std::stringstream text;
    text << in.rdbuf();
    const std::vector<uint8_t> bytes = rams::proto::golden::parseHex(text.str());
    std::ofstream(fs::path(argv[2]) / entry.path().stem(), std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    all.insert(all.end(), bytes.begin(), bytes.end());
    ++written;
  }
  std::ofstream(fs::path(argv[2]) / "all_frames", std::ios::binary)
      .write(reinterpret_cast<const char*>(all.data()), static_cast<std::streamsize>(all.size()));
  std::cout << "wrote " << written << " seeds to " << argv[2] << "\n";
  return written > 0 ? 0 : 1;
}

// Internal: turns a raw frame buffer whose payload is already in place into a delimited wire frame.
#pragma once

#include "rams/proto/frame_codec.hpp"

namespace rams::proto::detail {

// raw holds kMaxRawFrameSize bytes, the payload at raw + kHeaderSize; the header and CRC are written here.
size_t sealFrame(const FrameHeader& header, uint8_t* raw, size_t payload_size, uint8_t* out, size_t capacity);

}  // namespace rams::proto::detail

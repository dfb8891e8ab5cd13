// fuzz/request_fields.h: how fuzz_detect_request reads a multipart request out of fuzz bytes, and
// how fuzz_make_seeds writes one. A record is [field selector: 1 byte][length: 2 bytes, little
// endian][value]; the selector picks a name of kFields (the last name is one the parser must
// refuse). A short final record takes the bytes that are left.
#pragma once

#include <cstdint>
#include <map>
#include <string>

namespace pickpose::fuzz {

inline const char* const kFields[] = {"depth", "color", "camera", "obj_ids", "method", "roi",
                                      "base_from_camera", "judge", "grasp", "max_detections", "obj_id"};
constexpr int kNumFields = sizeof(kFields) / sizeof(kFields[0]);

inline std::map<std::string, std::string> DecodeFields(const std::uint8_t* data, std::size_t size) {
  std::map<std::string, std::string> fields;
  std::size_t at = 0;
  while (at + 3 <= size) {
    const char* name = kFields[data[at] % kNumFields];
    std::size_t n = data[at + 1] | (static_cast<std::size_t>(data[at + 2]) << 8);
    at += 3;
    if (n > size - at) n = size - at;
    fields[name] = std::string(reinterpret_cast<const char*>(data + at), n);
    at += n;
  }
  return fields;
}

inline std::string EncodeField(int selector, const std::string& value) {
  std::string out;
  out += static_cast<char>(selector);
  out += static_cast<char>(value.size() & 0xff);
  out += static_cast<char>((value.size() >> 8) & 0xff);
  return out + value.substr(0, 0xffff);
}

}  // namespace pickpose::fuzz

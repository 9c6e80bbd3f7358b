// A structural check of a DICOM file before GDCM parses it: every element, item and
// fragment must lie inside the file, sequences must close, and nesting stays shallow.
// Why: Debian's GDCM 3.0 is built with assertions on, and a truncated or corrupt file makes
// it abort the process (assert(is.good()) in gdcmReader.cxx and gdcmFileMetaInformation.cxx)
// or read past the end silently; this walk turns those files into one-line errors.
#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>

#include "dicom_file.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::dicom_detail {

namespace {

constexpr uint32_t kUndefined = 0xffffffffu;
constexpr int kMaxDepth = 32;

// The value representations of PS3.5 6.2: GDCM reads an unknown one as implicit VR, with a
// length taken from the wrong bytes (an 800 MB allocation found by fuzzing).
bool valid_vr(const char vr[2]) {
  static const char* const kVrs[] = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FD", "FL",
                                     "IS", "LO", "LT", "OB", "OD", "OF", "OL", "OV", "OW",
                                     "PN", "SH", "SL", "SQ", "SS", "ST", "SV", "TM", "UC",
                                     "UI", "UL", "UN", "UR", "US", "UT", "UV"};
  for (const char* v : kVrs)
    if (vr[0] == v[0] && vr[1] == v[1]) return true;
  return false;
}
// VRs with a 2-byte reserved field and a 4-byte length in explicit VR encodings.
bool long_vr(const char vr[2]) {
  static const char* const kLong[] = {"OB", "OW", "OF", "OD", "OL", "OV", "SQ",
                                      "UT", "UN", "UC", "UR", "SV", "UV"};
  for (const char* v : kLong)
    if (vr[0] == v[0] && vr[1] == v[1]) return true;
  return false;
}

struct Walker {
  std::ifstream in;
  uint64_t size = 0;
  std::string path;
  bool explicit_vr = true, big_endian = false;

  [[noreturn]] void fail(const std::string& what, uint64_t at) const {
    throw Error(path + ": not a readable DICOM file (" + what + " at byte " + std::to_string(at) +
                ")");
  }
  void read(uint64_t at, void* dst, size_t n) {
    if (at + n > size) fail("truncated", at);
    in.seekg(std::streamoff(at));
    in.read(static_cast<char*>(dst), std::streamsize(n));
    if (!in) fail("unreadable", at);
  }
  uint16_t u16(uint64_t at, bool big) {
    uint8_t b[2];
    read(at, b, 2);
    return big ? uint16_t(b[0] << 8 | b[1]) : uint16_t(b[1] << 8 | b[0]);
  }
  uint32_t u32(uint64_t at, bool big) {
    uint8_t b[4];
    read(at, b, 4);
    return big ? uint32_t(b[0]) << 24 | uint32_t(b[1]) << 16 | uint32_t(b[2]) << 8 | b[3]
               : uint32_t(b[3]) << 24 | uint32_t(b[2]) << 16 | uint32_t(b[1]) << 8 | b[0];
  }

  // Items (FFFE,E000) up to the sequence delimiter (FFFE,E0DD); each holds a data set, or
  // for encapsulated pixel data a fragment.
  uint64_t items(uint64_t at, int depth, bool fragments, bool expl, bool big) {
    if (depth > kMaxDepth) fail("sequences nested too deep", at);
    for (;;) {
      const uint16_t g = u16(at, big), e = u16(at + 2, big);
      const uint32_t len = u32(at + 4, big);
      at += 8;
      if (g != 0xfffe) fail("no item in a sequence", at - 8);
      if (e == 0xe0dd) return at;  // sequence delimiter
      if (e != 0xe000) fail("unexpected delimiter in a sequence", at - 8);
      if (len == kUndefined) {
        if (fragments) fail("a pixel data fragment of undefined length", at - 8);
        at = dataset(at, UINT64_MAX, depth + 1, true, expl, big);
      } else {
        if (at + len > size) fail("an item runs past the end of the file", at - 8);
        if (!fragments) dataset(at, at + len, depth + 1, false, expl, big);
        at += len;
      }
    }
  }

  // Elements from `at` to `end`, or to an item delimiter (FFFE,E00D) when delimited.
  uint64_t dataset(uint64_t at, uint64_t end, int depth, bool delimited, bool expl, bool big) {
    if (depth > kMaxDepth) fail("sequences nested too deep", at);
    while (delimited ? true : at < end) {
      if (!delimited && at + 8 > end) fail("an element header runs past its item", at);
      const uint16_t g = u16(at, big), e = u16(at + 2, big);
      if (g == 0xfffe) {
        if (e == 0xe00d && delimited) return at + 8;
        fail("unexpected delimiter", at);
      }
      uint32_t len;
      bool sq = false, ob = false, vr_un = false;
      uint64_t value;
      if (expl) {
        char vr[2];
        read(at + 4, vr, 2);
        const std::string v(vr, 2);
        if (!valid_vr(vr)) fail("an invalid value representation", at + 4);
        const bool long_form = long_vr(vr);
        sq = v == "SQ";
        ob = v == "OB" || v == "OW" || v == "UN";
        vr_un = v == "UN";
        len = long_form ? u32(at + 8, big) : u16(at + 6, big);
        value = at + (long_form ? 12 : 8);
      } else {
        len = u32(at + 4, big);
        value = at + 8;
      }
      if (len == kUndefined) {
        // Explicit: a sequence, or encapsulated pixel data (fragments); implicit: a sequence.
        const bool pixels = g == 0x7fe0 && e == 0x0010 && ob;
        // Only these may have an undefined length; GDCM asserts on any other VR.
        if (expl && !sq && !vr_un && !pixels)
          fail("element (" + hex(g) + "," + hex(e) + ") of undefined length", at);
        // An undefined-length UN holds implicit VR data sets (PS3.5 6.2.2).
        at = items(value, depth + 1, pixels, expl && !vr_un, big);
      } else {
        if (value + len > size || (!delimited && value + len > end))
          fail("element (" + hex(g) + "," + hex(e) + ") runs past the end of the file", at);
        if (sq) items_defined(value, value + len, depth + 1, expl, big);
        at = value + len;
      }
    }
    return at;
  }

  // A sequence of defined length: items until its end.
  void items_defined(uint64_t at, uint64_t end, int depth, bool expl, bool big) {
    if (depth > kMaxDepth) fail("sequences nested too deep", at);
    while (at < end) {
      const uint16_t g = u16(at, big), e = u16(at + 2, big);
      const uint32_t len = u32(at + 4, big);
      at += 8;
      if (g != 0xfffe || e != 0xe000) fail("no item in a sequence", at - 8);
      if (len == kUndefined) {
        at = dataset(at, UINT64_MAX, depth + 1, true, expl, big);
      } else {
        if (at + len > end) fail("an item runs past its sequence", at - 8);
        dataset(at, at + len, depth + 1, false, expl, big);
        at += len;
      }
    }
  }

  static std::string hex(uint16_t v) {
    char b[8];
    std::snprintf(b, sizeof b, "%04X", v);
    return b;
  }
};

}  // namespace

void check_structure(const std::string& path) {
  Walker w;
  w.path = path;
  w.in.open(path, std::ios::binary);
  if (!w.in) throw Error(path + ": cannot open");
  w.in.seekg(0, std::ios::end);
  w.size = uint64_t(w.in.tellg());
  char magic[4] = {};
  uint64_t at = 0;
  if (w.size >= 132) w.read(128, magic, 4);
  if (std::memcmp(magic, "DICM", 4) == 0) {
    // File meta (group 0002): always explicit VR little endian; it names the syntax.
    at = 132;
    std::string syntax;
    // A file with the preamble starts with its file meta; GDCM reads one that does not in
    // another way than the walk below (a declared length allocated, found by fuzzing).
    if (at + 8 > w.size || w.u16(at, false) != 0x0002) w.fail("no file meta information", at);
    while (at + 8 <= w.size && w.u16(at, false) == 0x0002) {
      const uint16_t e = w.u16(at + 2, false);
      char vr[2];
      w.read(at + 4, vr, 2);
      // The file meta holds no sequences; GDCM asserts on one there.
      if (!valid_vr(vr) || (vr[0] == 'S' && vr[1] == 'Q'))
        w.fail("an invalid value representation in the file meta", at + 4);
      const bool long_form = long_vr(vr);
      const uint32_t len = long_form ? w.u32(at + 8, false) : w.u16(at + 6, false);
      const uint64_t value = at + (long_form ? 12 : 8);
      if (len == kUndefined || value + len > w.size) w.fail("truncated file meta", at);
      if (e == 0x0010) {
        syntax.resize(len);
        w.read(value, &syntax[0], len);
        while (!syntax.empty() && (syntax.back() == '\0' || syntax.back() == ' '))
          syntax.pop_back();
      }
      at = value + len;
    }
    if (syntax == "1.2.840.10008.1.2") w.explicit_vr = false;
    if (syntax == "1.2.840.10008.1.2.2") w.big_endian = true;
    // Deflated data sets cannot be walked without inflating; GDCM reads those as they are.
    if (syntax == "1.2.840.10008.1.2.1.99") return;
  } else {
    // No preamble: a bare data set; explicit when bytes 4-5 look like a VR.
    char vr[2] = {};
    if (w.size >= 6) w.read(4, vr, 2);
    w.explicit_vr = valid_vr(vr);
  }
  if (at + 8 > w.size) w.fail("no data set", at);
  w.dataset(at, w.size, 0, false, w.explicit_vr, w.big_endian);
}

}  // namespace voxfuse::dicom_detail

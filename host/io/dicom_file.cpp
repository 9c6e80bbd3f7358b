// One DICOM file through GDCM: the attributes the series scanner needs (identity, geometry,
// scaling) for a classic image or every frame of an enhanced multi-frame one, DICOMDIR
// references, and the decoded pixels. GDCM is used (Debian's libgdcm-dev) because it decodes
// the compressed transfer syntaxes (JPEG baseline/lossless, JPEG-LS, JPEG 2000, RLE) itself.
#include "dicom_file.hpp"

#include <gdcmImage.h>
#include <gdcmReader.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmTrace.h>
#include <gdcmUIDs.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::dicom_detail {

namespace fs = std::filesystem;
using gdcm::Tag;

namespace {

// GDCM prints its own warnings and errors; ours name the file and the problem instead.
void quiet_gdcm() {
  static std::once_flag once;
  std::call_once(once, [] {
    gdcm::Trace::SetDebug(false);
    gdcm::Trace::SetWarning(false);
    gdcm::Trace::SetError(false);
  });
}

// --- Attribute access on a data set (strings trimmed of DICOM's padding) ---
std::string text(const gdcm::DataSet& ds, const Tag& t) {
  if (!ds.FindDataElement(t)) return "";
  const gdcm::DataElement& de = ds.GetDataElement(t);
  const gdcm::ByteValue* bv = de.GetByteValue();
  if (!bv || !bv->GetPointer()) return "";
  std::string s(bv->GetPointer(), bv->GetLength());
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  const size_t first = s.find_first_not_of(' ');
  return first == std::string::npos ? "" : s.substr(first);
}

// Backslash-separated decimal strings (DS, IS); an unparsable value ends the list.
std::vector<double> numbers(const gdcm::DataSet& ds, const Tag& t) {
  std::vector<double> out;
  const std::string s = text(ds, t);
  size_t p = 0;
  while (p < s.size()) {
    size_t e = s.find('\\', p);
    if (e == std::string::npos) e = s.size();
    const std::string part = s.substr(p, e - p);
    char* end = nullptr;
    const double v = std::strtod(part.c_str(), &end);
    if (end == part.c_str() || !std::isfinite(v)) break;
    out.push_back(v);
    p = e + 1;
  }
  return out;
}

double number(const gdcm::DataSet& ds, const Tag& t, double fallback) {
  const auto v = numbers(ds, t);
  return v.empty() ? fallback : v[0];
}

// A binary value (US, FD) read by hand: GDCM's Attribute<> asserts on a wrong length. The
// data sets here are little endian (explicit big endian was retired in 2004).
template <class T>
bool binary(const gdcm::DataSet& ds, const Tag& t, T* out) {
  if (!ds.FindDataElement(t)) return false;
  const gdcm::ByteValue* bv = ds.GetDataElement(t).GetByteValue();
  if (!bv || !bv->GetPointer() || bv->GetLength() < sizeof(T)) return false;
  std::memcpy(out, bv->GetPointer(), sizeof(T));
  return true;
}

int ushort(const gdcm::DataSet& ds, const Tag& t, int fallback) {
  uint16_t v;
  return binary(ds, t, &v) ? int(v) : fallback;
}

// The first item of sequence `seq` in ds, or nullptr.
const gdcm::DataSet* item(const gdcm::DataSet& ds, const Tag& seq, size_t index = 1) {
  if (!ds.FindDataElement(seq)) return nullptr;
  gdcm::SmartPointer<gdcm::SequenceOfItems> sq = ds.GetDataElement(seq).GetValueAsSQ();
  if (!sq || sq->GetNumberOfItems() < index) return nullptr;
  return &sq->GetItem(index).GetNestedDataSet();
}

// A functional group's item for one frame: its per-frame item, else the shared one.
struct Groups {
  const gdcm::DataSet* per_frame = nullptr;
  const gdcm::DataSet* shared = nullptr;
  const gdcm::DataSet* find(const Tag& group, const Tag& attribute) const {
    for (const gdcm::DataSet* ds : {per_frame, shared}) {
      if (!ds) continue;
      const gdcm::DataSet* g = item(*ds, group);
      if (g && g->FindDataElement(attribute)) return g;
    }
    return nullptr;
  }
};

const Tag kIop(0x0020, 0x0037), kIpp(0x0020, 0x0032), kPixelSpacing(0x0028, 0x0030);
const Tag kThickness(0x0018, 0x0050), kSpacingBetween(0x0018, 0x0088);
const Tag kSlope(0x0028, 0x1053), kIntercept(0x0028, 0x1052), kImageType(0x0008, 0x0008);
const Tag kRows(0x0028, 0x0010), kColumns(0x0028, 0x0011), kFrames(0x0028, 0x0008);

// Geometry and scaling from one data set (a classic file's top level, or a group's item).
void take_geometry(const gdcm::DataSet* orient, const gdcm::DataSet* pos,
                   const gdcm::DataSet* measures, Frame& f) {
  const auto iop = orient ? numbers(*orient, kIop) : std::vector<double>();
  const auto ipp = pos ? numbers(*pos, kIpp) : std::vector<double>();
  const auto ps = measures ? numbers(*measures, kPixelSpacing) : std::vector<double>();
  f.has_geometry = iop.size() == 6 && ipp.size() == 3 && ps.size() == 2;
  if (!f.has_geometry) return;
  for (int i = 0; i < 6; ++i) f.iop[i] = iop[i];
  for (int i = 0; i < 3; ++i) f.ipp[i] = ipp[i];
  f.pixel_spacing = {ps[0], ps[1]};
  f.slice_step = number(*measures, kSpacingBetween, number(*measures, kThickness, 0));
}

// The frames of an enhanced multi-frame file: per-frame functional groups (5200,9230) over
// the shared ones (5200,9229).
void enhanced_frames(const gdcm::DataSet& ds, int nframes, const Frame& base,
                     std::vector<Frame>& out) {
  const Tag per_frame_seq(0x5200, 0x9230), shared_seq(0x5200, 0x9229);
  gdcm::SmartPointer<gdcm::SequenceOfItems> per;
  if (ds.FindDataElement(per_frame_seq)) per = ds.GetDataElement(per_frame_seq).GetValueAsSQ();
  if (!per || int(per->GetNumberOfItems()) != nframes)
    throw Error(base.file + ": " + std::to_string(nframes) +
                " frames but no per-frame functional group for each");
  const Tag pos_g(0x0020, 0x9113), orient_g(0x0020, 0x9116), measures_g(0x0028, 0x9110);
  const Tag scale_g(0x0028, 0x9145), echo_g(0x0018, 0x9114), echo_t(0x0018, 0x9082);
  const Tag frame_type(0x0008, 0x9007);
  for (int k = 0; k < nframes; ++k) {
    Frame f = base;
    f.frame = k;
    Groups g{&per->GetItem(k + 1).GetNestedDataSet(), item(ds, shared_seq)};
    take_geometry(g.find(orient_g, kIop), g.find(pos_g, kIpp), g.find(measures_g, kPixelSpacing),
                  f);
    if (const gdcm::DataSet* s = g.find(scale_g, kSlope)) {
      f.slope = number(*s, kSlope, 1);
      f.inter = number(*s, kIntercept, 0);
    }
    if (const gdcm::DataSet* e = g.find(echo_g, echo_t)) {
      double te;
      if (binary(*e, echo_t, &te) && std::isfinite(te)) f.echo_time = te;
    }
    // Frame Type lives in a modality's own frame-type group (MR, CT, ...).
    for (const Tag& t : {Tag(0x0018, 0x9226), Tag(0x0018, 0x9329), Tag(0x0040, 0x9092)}) {
      if (const gdcm::DataSet* ft = g.find(t, frame_type)) {
        f.image_type = text(*ft, frame_type);
        break;
      }
    }
    out.push_back(std::move(f));
  }
}

// The files a DICOMDIR names, resolved against its folder or, when a writer stored them
// relative to a folder above it (Philips), the first ancestor where the first one exists.
std::vector<std::string> dicomdir_files(const std::string& path, const gdcm::DataSet& ds) {
  std::vector<std::string> rel;
  const Tag records(0x0004, 0x1220), file_id(0x0004, 0x1500);
  if (ds.FindDataElement(records)) {
    gdcm::SmartPointer<gdcm::SequenceOfItems> sq = ds.GetDataElement(records).GetValueAsSQ();
    for (size_t i = 1; sq && i <= sq->GetNumberOfItems(); ++i) {
      std::string id = text(sq->GetItem(i).GetNestedDataSet(), file_id);
      for (char& c : id)
        if (c == '\\') c = '/';
      if (!id.empty()) rel.push_back(id);
    }
  }
  if (rel.empty()) throw Error(path + ": DICOMDIR names no files");
  std::error_code ec;
  fs::path root = fs::absolute(path, ec).parent_path();
  for (fs::path p = root; !p.empty(); p = p.parent_path()) {
    if (fs::is_regular_file(p / rel[0], ec)) {
      root = p;
      break;
    }
    if (p == p.parent_path()) break;
  }
  std::vector<std::string> out;
  for (const auto& r : rel) out.push_back((root / r).string());
  return out;
}

}  // namespace

bool looks_like_dicom(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char head[132] = {};
  in.read(head, sizeof head);
  const auto n = in.gcount();
  if (n >= 132 && std::memcmp(head + 128, "DICM", 4) == 0) return true;
  return n >= 8 && head[0] == 0x08 && head[1] == 0x00;
}

std::string sop_class_name(const std::string& uid) {
  gdcm::UIDs u;
  if (u.SetFromUID(uid.c_str()) && u.GetName()) return u.GetName();
  return uid.empty() ? "no SOP class" : uid;
}

FileInfo read_file_info(const std::string& path) {
  quiet_gdcm();
  check_structure(path);
  gdcm::Reader reader;
  reader.SetFileName(path.c_str());
  bool ok = false;
  try {
    ok = reader.ReadUpToTag(Tag(0x7fe0, 0x0010));
  } catch (const std::exception& e) {
    throw Error(path + ": not a readable DICOM file (" + e.what() + ")");
  }
  if (!ok) throw Error(path + ": not a readable DICOM file");
  const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
  const gdcm::FileMetaInformation& meta = reader.GetFile().GetHeader();
  FileInfo info;
  std::string sop = text(ds, Tag(0x0008, 0x0016));
  if (sop.empty()) sop = text(meta, Tag(0x0002, 0x0002));
  if (sop == "1.2.840.10008.1.3.10") {  // Media Storage Directory Storage
    info.kind = FileInfo::kDicomDir;
    info.referenced = dicomdir_files(path, ds);
    return info;
  }
  // Every object holding pixels has Rows and Columns; SR, presentation states, ... do not.
  const int rows = ushort(ds, kRows, 0), cols = ushort(ds, kColumns, 0);
  if (!ds.FindDataElement(kRows) || !ds.FindDataElement(kColumns)) {
    info.kind = FileInfo::kNonImage;
    info.sop_class = sop;
    return info;
  }
  if (rows < 1 || cols < 1) throw Error(path + ": Rows or Columns missing or 0");
  Frame base;
  base.file = path;
  base.sop_class = sop;
  base.rows = rows;
  base.cols = cols;
  base.series_uid = text(ds, Tag(0x0020, 0x000e));
  base.series_number = text(ds, Tag(0x0020, 0x0011));
  base.description = text(ds, Tag(0x0008, 0x103e));
  base.modality = text(ds, Tag(0x0008, 0x0060));
  base.frame_of_reference = text(ds, Tag(0x0020, 0x0052));
  base.image_type = text(ds, kImageType);
  base.echo_time = number(ds, Tag(0x0018, 0x0081), -1);
  base.gantry_tilt = number(ds, Tag(0x0018, 0x1120), 0);
  base.slope = number(ds, kSlope, 1);
  base.inter = number(ds, kIntercept, 0);
  if (base.slope == 0) base.slope = 1;  // a slope of 0 would erase the image: as NIfTI, 1
  const double frames_value = number(ds, kFrames, 1);
  if (!(frames_value >= 1 && frames_value <= 1e6))
    throw Error(path + ": NumberOfFrames " + io_detail::num(frames_value) + " out of range");
  const int nframes = int(frames_value);
  if (nframes > 1 || ds.FindDataElement(Tag(0x5200, 0x9230))) {
    enhanced_frames(ds, std::max(nframes, 1), base, info.frames);
  } else {
    take_geometry(&ds, &ds, &ds, base);
    info.frames.push_back(base);
  }
  return info;
}

// The pixel module read by hand and handed to a gdcm::Image, which decodes the transfer
// syntax: gdcm::ImageReader would also interpret spacing, origin and direction itself and
// asserts on unusual values there (found by fuzzing); voxfuse takes those from the headers.
Pixels read_pixels(const std::string& path) {
  quiet_gdcm();
  check_structure(path);
  gdcm::Reader reader;
  reader.SetFileName(path.c_str());
  try {
    if (!reader.Read()) throw Error(path + ": GDCM cannot read the file");
    const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
    const gdcm::TransferSyntax ts = reader.GetFile().GetHeader().GetDataSetTransferSyntax();
    const Tag pixel_data(0x7fe0, 0x0010);
    if (!ds.FindDataElement(pixel_data)) throw Error(path + ": no pixel data");
    const int samples = ushort(ds, Tag(0x0028, 0x0002), 1);
    const int allocated = ushort(ds, Tag(0x0028, 0x0100), 0);
    const int stored = ushort(ds, Tag(0x0028, 0x0101), allocated);
    const int high = ushort(ds, Tag(0x0028, 0x0102), stored - 1);
    const int signed_rep = ushort(ds, Tag(0x0028, 0x0103), 0);
    const std::string pi = text(ds, Tag(0x0028, 0x0004));
    if (samples != 1)
      throw Error(path + ": colour image (" + std::to_string(samples) +
                  " samples per pixel), not a scalar volume");
    if (pi != "MONOCHROME1" && pi != "MONOCHROME2")
      throw Error(path + ": photometric interpretation " + (pi.empty() ? "missing" : pi) +
                  ", not a greyscale image");
    if ((allocated != 8 && allocated != 16 && allocated != 32) || stored < 1 ||
        stored > allocated || high != stored - 1 || signed_rep > 1)
      throw Error(path + ": pixel layout not supported (BitsAllocated " +
                  std::to_string(allocated) + ", BitsStored " + std::to_string(stored) +
                  ", HighBit " + std::to_string(high) + ", PixelRepresentation " +
                  std::to_string(signed_rep) + ")");
    Pixels p;
    p.cols = ushort(ds, kColumns, 0);
    p.rows = ushort(ds, kRows, 0);
    p.frames = int64_t(number(ds, kFrames, 1));
    if (p.cols < 1 || p.rows < 1 || p.frames < 1 || p.frames > 1000000)
      throw Error(path + ": Rows, Columns or NumberOfFrames out of range");
    if (allocated == 8 && signed_rep) throw Error(path + ": signed 8-bit pixels not supported");
    p.type = allocated == 8    ? DataType::U8
             : allocated == 16 ? (signed_rep ? DataType::I16 : DataType::U16)
             : signed_rep      ? DataType::I32
                               : throw Error(path + ": unsigned 32-bit pixels not supported");
    const size_t want = size_t(p.cols * p.rows * p.frames) * size_t(allocated / 8);
    gdcm::Image im;
    im.SetNumberOfDimensions(3);
    im.SetDimension(0, unsigned(p.cols));
    im.SetDimension(1, unsigned(p.rows));
    im.SetDimension(2, unsigned(p.frames));
    im.SetPixelFormat(gdcm::PixelFormat(1, allocated, stored, high, signed_rep));
    im.SetPhotometricInterpretation(
        gdcm::PhotometricInterpretation(gdcm::PhotometricInterpretation::GetPIType(pi.c_str())));
    im.SetTransferSyntax(ts);
    const gdcm::DataElement& de = ds.GetDataElement(pixel_data);
    // Uncompressed pixel data must hold every frame (GDCM would not say when it is short).
    if (!ts.IsEncapsulated() && (!de.GetByteValue() || de.GetByteValue()->GetLength() < want))
      throw Error(path + ": pixel data shorter than " + std::to_string(p.frames) + " frame(s) of " +
                  std::to_string(p.cols) + "x" + std::to_string(p.rows));
    im.SetDataElement(de);
    if (im.GetBufferLength() != want)
      throw Error(path + ": " + std::to_string(im.GetBufferLength()) + " bytes of pixels where " +
                  std::to_string(want) + " were expected");
    p.bytes.resize(want);
    if (!im.GetBuffer(reinterpret_cast<char*>(p.bytes.data())))
      throw Error(path + ": GDCM cannot decode the pixel data (transfer syntax " +
                  gdcm::TransferSyntax::GetTSString(ts) + ")");
    // Bits above BitsStored may hold overlays: masked off, sign-extended when signed.
    if (stored < allocated) {
      const int shift = allocated - stored;
      for (int64_t i = 0; i < p.cols * p.rows * p.frames; ++i) {
        if (allocated == 16) {
          uint16_t u;
          std::memcpy(&u, &p.bytes[2 * i], 2);
          u = signed_rep ? uint16_t(int16_t(u << shift) >> shift)
                         : uint16_t(u & (0xffffu >> shift));
          std::memcpy(&p.bytes[2 * i], &u, 2);
        } else if (allocated == 32) {
          uint32_t u;
          std::memcpy(&u, &p.bytes[4 * i], 4);
          u = signed_rep ? uint32_t(int32_t(u << shift) >> shift) : (u & (0xffffffffu >> shift));
          std::memcpy(&p.bytes[4 * i], &u, 4);
        } else {
          p.bytes[i] &= uint8_t(0xffu >> shift);
        }
      }
    }
    return p;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path + ": GDCM failed reading the image (" + e.what() + ")");
  }
}

}  // namespace voxfuse::dicom_detail

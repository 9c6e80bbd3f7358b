// The module voxfuse._voxfuse: voxfuse.Error (the library's one-line messages), devices,
// volumes from NumPy arrays or files, and the GIL-free runner every device call goes through.
#include <cmath>
#include <cstring>

#include "bindings.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::py_bind {
namespace {

// Thrown out of the library's callbacks when the Python callback raised (or Ctrl+C came);
// the stored Python exception is re-raised once the GIL is held again.
struct Stopped {};

// The message's first line, as the command prints it after "voxfuse: error: ".
std::string first_line(const std::string& m) {
  const auto nl = m.find('\n');
  return nl == std::string::npos ? m : m.substr(0, nl);
}

py::dict info_dict(const DeviceInfo& d) {
  py::dict out;
  out["index"] = d.index;
  out["platform"] = d.platform;
  out["platform_version"] = d.platform_version;
  out["name"] = d.name;
  out["type"] = d.type;
  out["vendor"] = d.vendor;
  out["driver_version"] = d.driver_version;
  out["opencl_c_version"] = d.opencl_c_version;
  out["compute_units"] = d.compute_units;
  out["global_mem_bytes"] = d.global_mem_bytes;
  out["max_alloc_bytes"] = d.max_alloc_bytes;
  out["max_work_group_size"] = d.max_work_group_size;
  out["image_support"] = d.image_support;
  return out;
}

std::shared_ptr<PyDevice> open_device(const std::string& request) {
  auto d = std::make_shared<PyDevice>();
  py::gil_scoped_release nogil;
  d->device = Device::open(request);
  return d;
}

DataType type_of(const py::dtype& dt, const std::string& what) {
  const char kind = dt.kind();
  const py::ssize_t size = dt.itemsize();
  const std::string order = py::str(dt.attr("byteorder")).cast<std::string>();
  const bool native = order == "=" || order == "|" || (order == "<" && PY_LITTLE_ENDIAN);
  if (native) {
    if (kind == 'u' && size == 1) return DataType::U8;
    if (kind == 'i' && size == 2) return DataType::I16;
    if (kind == 'u' && size == 2) return DataType::U16;
    if (kind == 'i' && size == 4) return DataType::I32;
    if (kind == 'f' && size == 4) return DataType::F32;
  }
  throw Error(what + ": unsupported dtype " + py::str(py::handle(dt)).cast<std::string>() +
              " (uint8, int16, uint16, int32 or float32, in native byte order)");
}

// A volume from an (X, Y, Z) array in Fortran order (x fastest, the library's layout): one
// copy of its bytes, no conversion. The grid's affine is row-major 4x4.
std::shared_ptr<PyVolume> make_volume(const py::array& a, const std::vector<double>& affine,
                                      const std::vector<double>& spacing, int sform_code,
                                      int qform_code, double slope, double inter,
                                      const std::string& what) {
  if (a.ndim() != 3)
    throw Error(what + ": a " + std::to_string(a.ndim()) + "-D array; a volume is 3-D [x, y, z]");
  if (!(a.flags() & py::array::f_style))
    throw Error(what + ": the array is not in Fortran order (x fastest)");
  if (affine.size() != 16 || spacing.size() != 3)
    throw Error(what + ": the affine needs 16 values and the spacing 3");
  auto out = std::make_shared<PyVolume>();
  Volume& v = out->volume;
  v.type = type_of(a.dtype(), what);
  v.source = what;
  for (int i = 0; i < 3; ++i) {
    if (a.shape(i) < 1) throw Error(what + ": an empty array");
    v.grid.dims[i] = a.shape(i);
    v.grid.spacing[i] = spacing[i];
    if (!std::isfinite(spacing[i]) || spacing[i] <= 0)
      throw Error(what + ": voxel spacing " + std::to_string(spacing[i]) + " is not above 0");
  }
  std::copy(affine.begin(), affine.end(), v.grid.affine.begin());
  if (const char* fault = affine_fault(v.grid.affine)) throw Error(what + ": the affine " + fault);
  v.grid.sform_code = sform_code;
  v.grid.qform_code = qform_code;
  if (!std::isfinite(slope) || !std::isfinite(inter))
    throw Error(what + ": the intensity scaling is not finite");
  v.scl_slope = slope == 0 ? 1.0 : slope;
  v.scl_inter = inter;
  v.bytes.resize(static_cast<size_t>(a.nbytes()));
  std::memcpy(v.bytes.data(), a.data(), v.bytes.size());
  return out;
}

}  // namespace

std::shared_ptr<PyDevice> device_of(const py::object& device) {
  if (py::isinstance<PyDevice>(device)) return device.cast<std::shared_ptr<PyDevice>>();
  if (py::isinstance<py::str>(device)) return open_device(device.cast<std::string>());
  if (!device.is_none()) throw py::type_error("device: a voxfuse.Device, a request string or None");
  static std::shared_ptr<PyDevice>* fallback = nullptr;  // leaked: lives as long as the process
  if (!fallback) fallback = new std::shared_ptr<PyDevice>(open_device(""));
  return *fallback;
}

py::array view(const py::dtype& dtype, std::vector<py::ssize_t> shape,
               std::vector<py::ssize_t> strides, const void* data, py::handle owner) {
  py::array a(dtype, std::move(shape), std::move(strides), data, owner);
  // Read-only: the buffer belongs to the library object.
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

py::dtype dtype_of(DataType t) {
  switch (t) {
    case DataType::U8:
      return py::dtype::of<uint8_t>();
    case DataType::I16:
      return py::dtype::of<int16_t>();
    case DataType::U16:
      return py::dtype::of<uint16_t>();
    case DataType::I32:
      return py::dtype::of<int32_t>();
    case DataType::F32:
      return py::dtype::of<float>();
  }
  return py::dtype::of<float>();
}

py::array volume_view(const Volume& v, py::handle owner) {
  const py::ssize_t s = static_cast<py::ssize_t>(type_size(v.type));
  const auto& d = v.grid.dims;
  return view(dtype_of(v.type), {d[0], d[1], d[2]}, {s, s * d[0], s * d[0] * d[1]}, v.bytes.data(),
              owner);
}

void Released::run(const std::function<void(const Tick&)>& f, const py::object& progress) {
  std::optional<py::error_already_set> raised;
  const bool has_progress = !progress.is_none();
  const Tick tick = [&](long long a, double b) {
    py::gil_scoped_acquire gil;
    try {
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      if (has_progress) progress(a, b);
    } catch (py::error_already_set& e) {
      raised.emplace(std::move(e));
      throw Stopped{};
    }
  };
  try {
    py::gil_scoped_release nogil;
    std::lock_guard<std::mutex> lock(device_->mutex);
    f(tick);
  } catch (const Stopped&) {
    if (raised) throw std::move(*raised);
    throw;
  }
}

void bind_core(py::module_& m) {
  // voxfuse.Error is both a ValueError (bad input, the most common case) and a RuntimeError
  // (a device that fails), so either except clause catches it.
  static py::exception<Error> error(
      m, "Error", py::make_tuple(py::handle(PyExc_ValueError), py::handle(PyExc_RuntimeError)));
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Error& e) {
      PyErr_SetString(error.ptr(), first_line(e.what()).c_str());
    } catch (const cl::Error& e) {
      PyErr_SetString(
          error.ptr(),
          (std::string("OpenCL call ") + e.what() + " failed: " + cl_error_name(e.err())).c_str());
    }
  });

  m.def("list_devices", [] {
    std::vector<DeviceInfo> all;
    {
      py::gil_scoped_release nogil;
      all = list_devices();
    }
    py::list out;
    for (const auto& d : all) out.append(info_dict(d));
    return out;
  });
  m.def("chosen_device_index",
        [](const std::string& request) { return select_device_index(request, list_devices()); });

  py::class_<PyDevice, std::shared_ptr<PyDevice>>(m, "Device")
      .def(py::init(&open_device), py::arg("request") = "")
      .def_property_readonly("info", [](const PyDevice& d) { return info_dict(d.device->info()); })
      .def_property_readonly("name", [](const PyDevice& d) { return d.device->info().name; })
      .def("describe", [](const PyDevice& d) { return d.device->describe(); })
      .def("__repr__",
           [](const PyDevice& d) { return "voxfuse.Device(\"" + d.device->info().name + "\")"; });

  py::class_<PyVolume, std::shared_ptr<PyVolume>>(m, "Volume")
      .def_property_readonly(
          "array", [](py::object self) { return volume_view(self.cast<PyVolume&>().volume, self); })
      .def_property_readonly("affine",
                             [](const PyVolume& v) {
                               return std::vector<double>(v.volume.grid.affine.begin(),
                                                          v.volume.grid.affine.end());
                             })
      .def_property_readonly("spacing", [](const PyVolume& v) { return v.volume.grid.spacing; })
      .def_property_readonly("xform_codes",
                             [](const PyVolume& v) {
                               return std::make_pair(v.volume.grid.sform_code,
                                                     v.volume.grid.qform_code);
                             })
      .def_property_readonly(
          "scaling",
          [](const PyVolume& v) { return std::make_pair(v.volume.scl_slope, v.volume.scl_inter); })
      .def_property_readonly("source", [](const PyVolume& v) { return v.volume.source; })
      .def_property_readonly("non_finite", [](const PyVolume& v) { return v.volume.non_finite(); })
      .def("to_float", [](const PyVolume& v) {
        const auto& d = v.volume.grid.dims;
        py::array_t<float, py::array::f_style> out({d[0], d[1], d[2]});
        const std::vector<float> f = v.volume.to_float();
        std::memcpy(out.mutable_data(), f.data(), f.size() * sizeof(float));
        return out;
      });
  m.def("make_volume", &make_volume, py::arg("array"), py::arg("affine"), py::arg("spacing"),
        py::arg("sform_code"), py::arg("qform_code"), py::arg("slope"), py::arg("inter"),
        py::arg("what"));
  m.def("probability_files", &probability_files, py::arg("folder"));
  m.def("tissue_of", &tissue_of, py::arg("path"));
  m.def("read_volume", [](const std::string& path) {
    auto out = std::make_shared<PyVolume>();
    py::gil_scoped_release nogil;
    out->volume = read_volume(path);
    return out;
  });
}

}  // namespace voxfuse::py_bind

PYBIND11_MODULE(_voxfuse, m) {
  m.doc() = "voxfuse's C++ library: classification, rendering and surfaces on OpenCL devices";
  voxfuse::py_bind::bind_core(m);
  voxfuse::py_bind::bind_classify(m);
  voxfuse::py_bind::bind_render(m);
  voxfuse::py_bind::bind_surfaces(m);
}

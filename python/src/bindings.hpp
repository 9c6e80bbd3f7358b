// Shared pieces of the Python module voxfuse._voxfuse: the device handle Python holds, NumPy
// views of library buffers, volumes built from NumPy arrays, and running device work with the
// GIL released (and a Python callback re-entered safely).
#pragma once

#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "voxfuse/device.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse::py_bind {

namespace py = pybind11;

/// A device as Python holds it. Its queue is used by one call at a time: `mutex` is taken
/// after the GIL is released, so several Python threads may share one device.
struct PyDevice {
  std::shared_ptr<Device> device;
  std::mutex mutex;
};

/// A library volume held by Python (read from a file or built from an array).
struct PyVolume {
  Volume volume;
};

/// The device for `device`: a PyDevice, a request string ("", "pocl", "cpu", an index), or
/// None (the module's default device, opened once).
std::shared_ptr<PyDevice> device_of(const py::object& device);

/// A NumPy view of `bytes` owned by `owner` (kept alive as the array's base), with the given
/// shape and strides in bytes.
py::array view(const py::dtype& dtype, std::vector<py::ssize_t> shape,
               std::vector<py::ssize_t> strides, const void* data, py::handle owner);
/// The NumPy dtype of a library data type.
py::dtype dtype_of(DataType t);
/// A volume's voxels as an (X, Y, Z) Fortran-ordered view owned by `owner`.
py::array volume_view(const Volume& v, py::handle owner);

/// What device work calls between its steps: tick(a, b) calls the Python progress callback
/// progress(a, b) with the GIL held and checks for Ctrl+C.
using Tick = std::function<void(long long, double)>;

/// Runs work with the GIL released and the device's mutex held. A Python exception raised
/// in a tick (by the callback, or KeyboardInterrupt) stops the work and is re-raised here.
class Released {
 public:
  explicit Released(std::shared_ptr<PyDevice> device) : device_(std::move(device)) {}
  /// Calls f(tick).
  void run(const std::function<void(const Tick&)>& f, const py::object& progress = py::none());

 private:
  std::shared_ptr<PyDevice> device_;
};

/// Registers the functions of each part of the module.
void bind_core(py::module_& m);
void bind_classify(py::module_& m);
void bind_render(py::module_& m);
void bind_surfaces(py::module_& m);

}  // namespace voxfuse::py_bind

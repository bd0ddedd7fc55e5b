// Python bindings of the sim component (uvms._core.sim).
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace uvms::python {
void bindSim(py::module_& m) { (void)m; }
}  // namespace uvms::python

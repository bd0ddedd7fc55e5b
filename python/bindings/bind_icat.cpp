// Python bindings of the icat component (uvms._core.icat).
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace uvms::python {
void bindIcat(py::module_& m) { (void)m; }
}  // namespace uvms::python

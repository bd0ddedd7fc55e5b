// Python bindings of the coop component (uvms._core.coop).
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace uvms::python {
void bindCoop(py::module_& m) { (void)m; }
}  // namespace uvms::python

// Python bindings of the model component (uvms._core.model).
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace uvms::python {
void bindModel(py::module_& m) { (void)m; }
}  // namespace uvms::python

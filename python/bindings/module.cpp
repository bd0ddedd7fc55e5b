// The extension module uvms._core. Each component binds itself in its own bind_<component>.cpp;
// this file only assembles the submodules.
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace uvms::python {
void bindIcat(py::module_& m);
void bindModel(py::module_& m);
void bindSim(py::module_& m);
void bindCoop(py::module_& m);
}  // namespace uvms::python

PYBIND11_MODULE(_core, m) {
  m.doc() = "uvms native core: iCAT solver, UVMS kinematics and tasks, simulation, cooperation";
  auto icat = m.def_submodule("icat", "iCAT task-priority solver (algorithm.md sections 2-3, 7)");
  uvms::python::bindIcat(icat);
  auto model = m.def_submodule("model", "UVMS kinematic model and tasks (algorithm.md sections 4-5)");
  uvms::python::bindModel(model);
  auto sim = m.def_submodule("sim", "Kinematic mission simulation");
  uvms::python::bindSim(sim);
  auto coop = m.def_submodule("coop", "Cooperative transport (algorithm.md section 8)");
  uvms::python::bindCoop(coop);
}

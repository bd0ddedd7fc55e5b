// The extension module uvms._core. Each component binds itself in its own bind_<component>.cpp;
// this file only assembles the submodules.
#include <pybind11/pybind11.h>

#include "errors.hpp"

namespace py = pybind11;

namespace uvms::python {
void bindIcat(py::module_& m);
void bindModel(py::module_& m);
void bindSim(py::module_& m);
void bindCoop(py::module_& m);
void bindCompact(py::module_& m);
}  // namespace uvms::python

PYBIND11_MODULE(_core, m) {
  m.doc() = "uvms native core: iCAT solver, UVMS kinematics and tasks, simulation, cooperation";
  py::register_exception<uvms::python::ControlError>(m, "ControlError", PyExc_RuntimeError);
  auto icat =
      m.def_submodule("icat", "iCAT task-priority solver (paper section II; two-run scheme: section IV-A)");
  uvms::python::bindIcat(icat);
  auto model = m.def_submodule("model", "UVMS kinematic model and tasks (paper sections II-III)");
  uvms::python::bindModel(model);
  auto sim = m.def_submodule("sim", "Kinematic mission simulation");
  uvms::python::bindSim(sim);
  auto coop = m.def_submodule("coop", "Cooperative transport (paper section IV, eqs. 8-14)");
  uvms::python::bindCoop(coop);
  uvms::python::bindCompact(coop);
}

// flexctrl's C++ core (CMakeLists.txt builds it at install time as flexctrl._cpp): hot
// paths without their Python glue, each calling the same Pinocchio algorithms as the
// Python code does (the hierarchical solver is in hierarchy.cpp).
//
// Rk4Core (rk4.hpp): the Pinocchio plant's RK4 step.
//
// StateKernel (state_kernel.hpp): what flexctrl.model.state.RobotState reads from
// Pinocchio at one (q, v), packed into one vector. HierarchySolver (hierarchy.cpp) and
// the fused VS step VSStack (stack.hpp, stack.cpp) and the closed loop of a compiled
// step and this plant (loop.cpp) are registered at the end.

#include "rk4.hpp"
#include "state_kernel.hpp"

#include <eigenpy/eigenpy.hpp>

using flexctrl::ConstRef;
using flexctrl::Matrix;
using flexctrl::Model;
using flexctrl::Rk4Core;
using flexctrl::StateKernel;
using flexctrl::Vector;
using flexctrl::Data;
namespace bp = boost::python;

void register_hierarchy();  // hierarchy.cpp
void register_stack();  // stack.cpp
void register_loop();  // loop.cpp

BOOST_PYTHON_MODULE(_cpp) {
  eigenpy::enableEigenPy();
  // the versions this module was compiled against (flexctrl/native.py checks them first)
  bp::scope().attr("PINOCCHIO_VERSION") = FLEXCTRL_PINOCCHIO_VERSION;
  bp::scope().attr("EIGENPY_VERSION") = FLEXCTRL_EIGENPY_VERSION;
  eigenpy::enableEigenPySpecific<Matrix>();
  bp::class_<Rk4Core, boost::noncopyable>(
      "Rk4Core", bp::init<const Model &, const Matrix &, const Vector &>(
                     bp::args("self", "model", "KD", "Kq_rest")))
      .def("step", &Rk4Core::step, bp::args("self", "y", "h", "fa", "fm", "fb", "tau"))
      .def("step_measured", &Rk4Core::step_measured,
           bp::args("self", "y", "h", "fa", "fm", "fb", "tau"))
      .def("acceleration", &Rk4Core::acceleration, bp::args("self", "y", "f", "tau"));
  bp::class_<StateKernel, boost::noncopyable>(
      "StateKernel",
      bp::init<const Model &, std::size_t, const bp::list &, Eigen::Index, double, double,
               const Matrix &, const Matrix &, const Matrix &, const Vector &>(
          bp::args("self", "model", "frame", "base_joints", "k", "total_mass", "arm_mass",
                   "D_m", "K_b", "D_b", "base_rest")))
      .def("compute", &StateKernel::compute, bp::args("self", "q", "v", "a_b"))
      .def("compute_predicted", &StateKernel::compute_predicted, bp::args("self", "q", "v"));
  register_hierarchy();
  register_stack();
  register_loop();
}

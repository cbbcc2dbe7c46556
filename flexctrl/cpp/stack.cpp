// VSStack (stack.hpp) registered for Python: the fused VS step.

#include "stack.hpp"

#include <eigenpy/eigenpy.hpp>

using flexctrl::VSStack;
using flexctrl::StateKernel;
namespace bp = boost::python;

void register_stack() {
  bp::class_<VSStack, boost::noncopyable>(
      "VSStack", bp::init<const StateKernel &, bool, const bp::list &, const bp::list &, double>(
                     bp::args("self", "kernel", "predicted", "kinds", "params", "rcond")))
      .def("add_end_tip", &VSStack::add_end_tip,
           bp::args("self", "level", "S", "point", "kp", "kv"))
      .def("add_yielding_end_tip", &VSStack::add_yielding_end_tip,
           bp::args("self", "level", "S", "point", "kp", "kv", "U", "Delta", "omega", "wall",
                    "axes", "G", "deflection0", "limits"))
      .def("add_imposed_force", &VSStack::add_imposed_force,
           bp::args("self", "level", "axes", "G", "diagonal", "v_des", "load", "metric"))
      .def("add_posture", &VSStack::add_posture,
           bp::args("self", "level", "nominal", "kp", "kv"))
      .def("set_logs", &VSStack::set_logs,
           bp::args("self", "end_tip", "S", "point", "force", "det_a", "det_a_matrix",
                    "det_b_path", "det_b_matrix"))
      .def("step", &VSStack::step, bp::args("self", "q", "v", "a_b"));
}

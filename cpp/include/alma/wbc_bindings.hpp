// Registration of the module's parts (one function per binding file).
#pragma once

#include <nanobind/nanobind.h>

#include "alma/types.hpp"

namespace alma::py {
RobotIndex robot_index(const nanobind::dict& d);
void bind_wbc(nanobind::module_& m);
void bind_hqp(nanobind::module_& m);
void bind_estimator(nanobind::module_& m);
}  // namespace alma::py

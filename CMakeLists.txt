# The compiled whole-body control core (issue 14): alma._native, a nanobind module over
# Pinocchio (model, dynamics terms), Eigen and eiquadprog (the cascade's level QPs).
# Built by scikit-build-core inside `pip install .`; sources in cpp/.
cmake_minimum_required(VERSION 3.18)
project(alma_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
option(ALMA_SANITIZE "build with -fsanitize=address,undefined (make test-asan)" OFF)

# (Pinocchio's config finds Boost through its own BoostConfig; coal's uses write_file)
set(CMAKE_POLICY_DEFAULT_CMP0167 NEW)
set(CMAKE_WARN_DEPRECATED OFF CACHE BOOL "" FORCE)
find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)

# The cmeel prefix (Pinocchio, Eigen, urdfdom headers, eiquadprog) of the Python that builds us.
execute_process(COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
                OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE _cmeel_rc)
if(NOT _cmeel_rc EQUAL 0)
  message(FATAL_ERROR "python -m cmeel cmake failed: install libpinocchio[build] (requirements.txt)")
endif()
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")

execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
find_package(nanobind CONFIG REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(pinocchio REQUIRED)
find_package(eiquadprog REQUIRED)

# Pinocchio-heavy code lives in two translation units (robot_model.cpp, estimator_kinematics.cpp;
# ~60 s / 2.6 GB each).
set(ALMA_CORE_SOURCES
  cpp/src/robot_model.cpp
  cpp/src/householder.cpp
  cpp/src/hqp_factor.cpp
  cpp/src/qp_backend.cpp
  cpp/src/hqp.cpp
  cpp/src/hqp_full_qp.cpp
  cpp/src/tasks_priority1.cpp
  cpp/src/tasks_motion.cpp
  cpp/src/assembly.cpp
  cpp/src/payload.cpp
  cpp/src/limbs.cpp
  cpp/src/wbc.cpp
  # the state estimator (issue 15): the filter (Eigen), its leg kinematics (Pinocchio: one unit)
  cpp/src/estimator.cpp
  cpp/src/estimator_memory.cpp
  cpp/src/estimator_kinematics.cpp
)
set(ALMA_BINDING_SOURCES cpp/src/bindings.cpp cpp/src/bindings_wbc.cpp cpp/src/bindings_hqp.cpp
  cpp/src/bindings_estimator.cpp)

nanobind_add_module(_native NOMINSIZE NOSTRIP ${ALMA_CORE_SOURCES} ${ALMA_BINDING_SOURCES})
target_include_directories(_native PRIVATE cpp/include)
# Imported targets' headers (Pinocchio, Eigen, eiquadprog) are SYSTEM: their warnings are not ours.
target_link_libraries(_native PRIVATE pinocchio::pinocchio_parsers pinocchio::pinocchio_default
                      eiquadprog::eiquadprog Eigen3::Eigen)
target_compile_definitions(_native PRIVATE PINOCCHIO_URDFDOM_TYPEDEF_SHARED_PTR)
# Warnings on the project's own sources are errors (-O3, never -Os: NOMINSIZE above; NOSTRIP
# keeps the symbols for perf and callgrind).
set_source_files_properties(${ALMA_CORE_SOURCES} ${ALMA_BINDING_SOURCES} PROPERTIES
  COMPILE_OPTIONS "-Wall;-Wextra;-Werror")
target_compile_options(_native PRIVATE -O3)
# (No -march: Eigen's alignment must match the prebuilt libpinocchio's, or objects crossing into
# it break; the Householder kernels get AVX2/FMA clones chosen at load time instead.)
# `#pragma omp simd` in the Householder kernels (vectorised reductions; no OpenMP runtime)
set_source_files_properties(cpp/src/householder.cpp PROPERTIES COMPILE_OPTIONS "-Wall;-Wextra;-Werror;-fopenmp-simd")
if(ALMA_SANITIZE)
  # Eigen turns off "malloc is already aligned" under ASan, which changes how it frees memory:
  # keep the ABI of the uninstrumented libpinocchio (glibc's and ASan's malloc align to 16).
  target_compile_definitions(_native PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=1)
  target_compile_options(_native PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                         -fno-sanitize-recover=undefined)
  target_link_options(_native PRIVATE -fsanitize=address,undefined)
endif()
# Runtime: the installed cmeel prefix beside the package (site-packages/cmeel.prefix/lib), so
# `import alma._native` needs no LD_LIBRARY_PATH; the build-time prefix too (editable builds
# load the module from build/editable).
set(ALMA_RPATH "$ORIGIN/../cmeel.prefix/lib")
if(NOT SKBUILD_STATE STREQUAL "wheel")  # (not in a wheel: the build-time prefix is a temp dir there)
  list(APPEND ALMA_RPATH "${CMEEL_PREFIX}/lib")
endif()
set_target_properties(_native PROPERTIES
  INSTALL_RPATH "${ALMA_RPATH}"
  BUILD_WITH_INSTALL_RPATH ON)

install(TARGETS _native LIBRARY DESTINATION alma)

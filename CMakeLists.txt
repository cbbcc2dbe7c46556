# flexctrl's optional C++ core (flexctrl/cpp/*.cpp -> the extension module flexctrl._cpp),
# built at install time by scikit-build-core (pyproject.toml). Pinocchio and eigenpy come in
# through the CMake packages their wheels ship (site-packages/cmeel.prefix/lib/cmake), so
# their compile definitions, include paths and libraries are theirs, not copied here.
#
# Without a C++ compiler (or with FLEXCTRL_NATIVE=0 at install time) nothing is compiled:
# the install succeeds and flexctrl runs its Python path (flexctrl/native.py says so once).
cmake_minimum_required(VERSION 3.18)
project(flexctrl LANGUAGES NONE)

# The URDFs: installed into the wheel as flexctrl/urdf (an editable install reads urdf/
# of the source tree; flexctrl.loaders.urdf_directory looks in both places).
install(DIRECTORY urdf/ DESTINATION flexctrl/urdf)

set(_why "")
if(DEFINED ENV{FLEXCTRL_NATIVE} AND "$ENV{FLEXCTRL_NATIVE}" MATCHES "^(0|false|no|off)$")
  set(_why "FLEXCTRL_NATIVE=$ENV{FLEXCTRL_NATIVE} at install time")
else()
  include(CheckLanguage)
  check_language(CXX)
  if(NOT CMAKE_CXX_COMPILER)
    set(_why "no working C++ compiler (CXX=$ENV{CXX})")
  endif()
endif()
if(NOT _why STREQUAL "")
  message(WARNING "flexctrl: the C++ core is not built (${_why}); flexctrl runs its Python "
                  "path (same results, slower)")
  return()
endif()

enable_language(CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)  # -O3 -DNDEBUG
endif()

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
# Where the pin wheel keeps Pinocchio, eigenpy and Boost (of the build environment)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
          "import pathlib, pinocchio as p; print(next(x for x in pathlib.Path(p.__file__).resolve().parents if x.name == 'cmeel.prefix'))"
  OUTPUT_VARIABLE _cmeel_prefix OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _found)
if(NOT _found EQUAL 0)
  message(FATAL_ERROR "flexctrl: Pinocchio (the 'pin' wheel) is not importable by "
                      "${Python_EXECUTABLE}")
endif()
list(PREPEND CMAKE_PREFIX_PATH "${_cmeel_prefix}")
find_package(pinocchio REQUIRED CONFIG)
find_package(eigenpy REQUIRED CONFIG)

# The versions the core is built against; flexctrl/native.py refuses to load it under others.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
          "import importlib.metadata as m, numpy, pinocchio, eigenpy; print(pinocchio.__version__, eigenpy.__version__, numpy.__version__, m.version('cmeel-boost'), sep=';')"
  OUTPUT_VARIABLE _versions OUTPUT_STRIP_TRAILING_WHITESPACE)
list(GET _versions 0 FLEXCTRL_PINOCCHIO_VERSION)
list(GET _versions 1 FLEXCTRL_EIGENPY_VERSION)
list(GET _versions 2 FLEXCTRL_NUMPY_VERSION)
list(GET _versions 3 FLEXCTRL_BOOST_VERSION)

python_add_library(_cpp MODULE WITH_SOABI
                   flexctrl/cpp/native.cpp flexctrl/cpp/hierarchy.cpp
                   flexctrl/cpp/stack.cpp flexctrl/cpp/loop.cpp)
target_link_libraries(_cpp PRIVATE pinocchio::pinocchio_default eigenpy::eigenpy)
target_compile_definitions(_cpp PRIVATE
  FLEXCTRL_PINOCCHIO_VERSION="${FLEXCTRL_PINOCCHIO_VERSION}"
  FLEXCTRL_EIGENPY_VERSION="${FLEXCTRL_EIGENPY_VERSION}")
# At run time the libraries are those of the environment the package is installed in:
# site-packages/flexctrl/_cpp*.so -> site-packages/cmeel.prefix/lib
set_target_properties(_cpp PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")
install(TARGETS _cpp LIBRARY DESTINATION flexctrl)

configure_file(flexctrl/cpp/_cpp_build.py.in "${CMAKE_CURRENT_BINARY_DIR}/_cpp_build.py" @ONLY)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/_cpp_build.py" DESTINATION flexctrl)
message(STATUS "flexctrl: C++ core against Pinocchio ${FLEXCTRL_PINOCCHIO_VERSION}, eigenpy "
               "${FLEXCTRL_EIGENPY_VERSION}, NumPy ${FLEXCTRL_NUMPY_VERSION}, Boost "
               "${FLEXCTRL_BOOST_VERSION} (${_cmeel_prefix})")

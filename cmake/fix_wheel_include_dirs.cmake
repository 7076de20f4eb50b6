# Injected by scripts/build_msgs.sh with -DCMAKE_PROJECT_INCLUDE=... (never by CMakeLists.txt,
# which stays a standard ament_cmake file for colcon on a real ROS 2 Jazzy install).
#
# The ROS 2 message wheels export CMake targets whose INTERFACE_INCLUDE_DIRECTORIES name the
# Python of the machine they were built on (/opt/python/<abi>/include/python3.X and that
# Python's numpy include directory). CMake refuses imported targets with non-existent include
# paths. At the end of configuration we rewrite those paths to this interpreter's Python and
# numpy include directories, and drop any other non-existent path with a message.

function(_contact_aware_fix_wheel_include_dirs)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
  get_directory_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" IMPORTED_TARGETS)
  set(_fixed 0)
  foreach(_t IN LISTS _targets)
    get_target_property(_dirs ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_new "")
    set(_changed FALSE)
    foreach(_d IN LISTS _dirs)
      if(_d MATCHES "^\\$<" OR EXISTS "${_d}")
        list(APPEND _new "${_d}")
      elseif(_d MATCHES "/numpy/(_core|core)/include$")
        list(APPEND _new ${Python3_NumPy_INCLUDE_DIRS})
        set(_changed TRUE)
      elseif(_d MATCHES "/include/python3\\.[0-9]+$")
        list(APPEND _new ${Python3_INCLUDE_DIRS})
        set(_changed TRUE)
      else()
        message(STATUS "fix_wheel_include_dirs: dropping non-existent include dir ${_d} of ${_t}")
        set(_changed TRUE)
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _new)
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_new}")
      math(EXPR _fixed "${_fixed} + 1")
    endif()
  endforeach()
  message(STATUS "fix_wheel_include_dirs: rewrote include dirs of ${_fixed} imported targets")
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _contact_aware_fix_wheel_include_dirs)

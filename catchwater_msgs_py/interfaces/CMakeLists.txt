cmake_minimum_required(VERSION 3.16)
project(catchwater_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# The PyPI message wheels export include directories from their build machine
# (/opt/python/...), which do not exist here; CMake refuses such targets, so
# drop every non-existent include directory from the imported targets.
function(_catchwater_prune_includes)
  get_property(_dirs DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_t IN LISTS _dirs)
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(_inc)
      set(_kept "")
      foreach(_d IN LISTS _inc)
        if(EXISTS "${_d}" OR _d MATCHES "^\\$<")
          list(APPEND _kept "${_d}")
        endif()
      endforeach()
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endforeach()
endfunction()
file(GLOB _msgs RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} msg/*.msg)
file(GLOB _srvs RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} srv/*.srv)
list(SORT _msgs)
list(SORT _srvs)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_msgs}
  ${_srvs}
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

# After generation: it finds more message packages (service_msgs, ...).
_catchwater_prune_includes()

ament_export_dependencies(rosidl_default_runtime)
ament_package()

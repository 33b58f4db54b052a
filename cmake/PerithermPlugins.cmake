if(PERITHERM_HAVE_CUDA AND NOT DEFINED CMAKE_CUDA20_STANDARD_COMPILE_OPTION)
  # CMake < 3.27 does not know that nvcc >= 12 takes -std=c++20 (the kernel
  # headers need C++20: std::span); tell it, for every plugin's CUDA sources.
  set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20")
  set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20")
endif()
# peritherm_add_plugin(NAME name SOURCES ... [CUDA_SOURCES ...] [LIBRARIES ...])
# Declares an in-tree plugin: a static library whose entry function
#   void peritherm::plugins::register_<name>(peritherm::Registry&)
# is called by the generated builtin_plugins.cpp. CUDA_SOURCES are compiled
# only when the CUDA backend is on (and PERITHERM_HAVE_CUDA is defined).
set_property(GLOBAL PROPERTY PERITHERM_BUILTIN_PLUGINS "")
function(peritherm_add_plugin)
  cmake_parse_arguments(P "" "NAME" "SOURCES;CUDA_SOURCES;LIBRARIES" ${ARGN})
  set(tgt peritherm_plugin_${P_NAME})
  set(srcs ${P_SOURCES})
  if(PERITHERM_HAVE_CUDA AND P_CUDA_SOURCES)
    list(APPEND srcs ${P_CUDA_SOURCES})
  endif()
  add_library(${tgt} STATIC ${srcs})
  target_link_libraries(${tgt} PUBLIC peritherm ${P_LIBRARIES})
  target_include_directories(${tgt} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  if(PERITHERM_HAVE_CUDA AND P_CUDA_SOURCES)
    target_compile_definitions(${tgt} PUBLIC PERITHERM_HAVE_CUDA=1)
    target_link_libraries(${tgt} PUBLIC CUDA::cudart)
    set_target_properties(${tgt} PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
  endif()
  set_property(GLOBAL APPEND PROPERTY PERITHERM_BUILTIN_PLUGINS ${P_NAME})
endfunction()

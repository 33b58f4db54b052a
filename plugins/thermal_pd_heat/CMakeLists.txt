# pd_heat: peridynamic transient heat conduction integrated with SUNDIALS CVODE.
# Built only when SUNDIALS (>= 6, with an explicit SUNContext) is found.
if(SUNDIALS_FOUND AND TARGET SUNDIALS::cvode)
  peritherm_add_plugin(NAME thermal_pd_heat
    SOURCES pd_heat.cpp steady_profile.cpp nvector_threads.cpp
    LIBRARIES SUNDIALS::cvode SUNDIALS::nvecserial SUNDIALS::sunlinsolspgmr
              SUNDIALS::sunlinsolband SUNDIALS::sunmatrixband
              peritherm_plugin_thermal_fields)
  target_compile_options(peritherm_plugin_thermal_pd_heat PRIVATE -Wall -Wextra)
else()
  message(STATUS "Peritherm: SUNDIALS not found; the pd_heat thermal field is not built")
endif()

peritherm_add_plugin(NAME thermal_fields SOURCES thermal_fields.cpp profiles.cpp)
# Relative profile-file names fall back to the source tree's data/ folder
# (after the deck directory and $PERITHERM_DATA_DIR).
target_compile_definitions(peritherm_plugin_thermal_fields PRIVATE
  PERITHERM_DATA_DIR_DEFAULT="${PROJECT_SOURCE_DIR}/data")
target_compile_options(peritherm_plugin_thermal_fields PRIVATE -Wall -Wextra)

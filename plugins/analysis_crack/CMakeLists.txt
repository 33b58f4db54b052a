# Crack analysis: tip history, crack path, type, wavelength, amplitude,
# branches (docs/analysis.md). Registers analysis `crack`.
peritherm_add_plugin(NAME analysis_crack SOURCES crack_analysis.cpp analysis_crack.cpp analyze_command.cpp)
target_compile_options(peritherm_plugin_analysis_crack PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)

# Install rules: the library (and, shared, its image module), its public headers, the CLI, the
# exported voxfuse::voxfuse target with voxfuseConfig.cmake / voxfuseConfigVersion.cmake, and
# voxfuse.pc.
# Kernels are embedded in the library, so nothing else is needed at run time.
include(CMakePackageConfigHelpers)

set(VOXFUSE_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/voxfuse CACHE STRING
    "Where voxfuseConfig.cmake is installed, relative to the prefix")

install(TARGETS voxfuse EXPORT voxfuseTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS voxfuse_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# A shared libvoxfuse loads OpenImageIO's side from the module beside it.
if(VOXFUSE_IMAGE_MODULE)
  install(TARGETS voxfuse_images LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/voxfuse DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.hpp")
# voxfuse/render.hpp includes "common/fusion_table.h", the kernels' table of fusion methods.
install(FILES ${PROJECT_SOURCE_DIR}/kernels/common/fusion_table.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/voxfuse/common)

install(EXPORT voxfuseTargets NAMESPACE voxfuse:: DESTINATION ${VOXFUSE_INSTALL_CMAKEDIR})
# A static libvoxfuse brings its private dependencies to the consumer's link.
if(VOXFUSE_SHARED)
  set(VOXFUSE_CONFIG_STATIC OFF)
else()
  set(VOXFUSE_CONFIG_STATIC ON)
endif()
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/voxfuseConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/voxfuseConfig.cmake
                              INSTALL_DESTINATION ${VOXFUSE_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/voxfuseConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/voxfuseConfig.cmake ${PROJECT_BINARY_DIR}/voxfuseConfigVersion.cmake
        DESTINATION ${VOXFUSE_INSTALL_CMAKEDIR})

# pkg-config: paths relative to the .pc file, so the installed tree can be moved.
file(RELATIVE_PATH VOXFUSE_PC_PREFIX "/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/")
string(REGEX REPLACE "/$" "" VOXFUSE_PC_PREFIX "\${pcfiledir}/${VOXFUSE_PC_PREFIX}")
if(VOXFUSE_SHARED)
  set(VOXFUSE_PC_PRIVATE "")
else()
  set(VOXFUSE_PC_PRIVATE "Requires.private: OpenImageIO cpp-httplib zlib libdeflate\nLibs.private: -lgdcmMSFF -lmeshoptimizer -lnifti2 -lznz -lpthread -lm")
endif()
configure_file(${PROJECT_SOURCE_DIR}/cmake/voxfuse.pc.in ${PROJECT_BINARY_DIR}/voxfuse.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/voxfuse.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# The sensor package: a Debian package `seamtrack-sensor` for the sensor
# computer, made by CPack (DEB) from the `sensor` install component, for amd64
# (native build) or arm64 (the `aarch64` preset). What it installs (FHS):
#
#   /usr/bin/seamtrackd                     the sensor daemon (firmware/)
#   /usr/bin/seamtrack                      the CLI (sensor-side subcommands)
#   /lib/systemd/system/seamtrackd.service  the unit (firmware/deploy/)
#   /etc/seamtrack/seamtrackd.yaml          default config, a dpkg conffile
#   /usr/share/seamtrack/sensor.yaml        the default sensor model
#   /usr/share/seamtrack/examples/seamtrackd.yaml  the annotated example
#   /usr/share/doc/seamtrack-sensor/        firmware README, PROTOCOL.md
#   /usr/lib/<multiarch>/wireshark/plugins/seamtrack.lua
#                                           the Wireshark dissector (net/wireshark/)
#
# postinst makes the system user `seamtrack` that the unit runs as
# (User=seamtrack; the config is 0644: it holds no secrets); the daemon is NOT enabled or
# started by the package: the integrator edits the config, then runs
# `systemctl enable --now seamtrackd`. An upgrade restarts it if it was
# enabled; prerm stops it on removal. toolchain/package-test.sh round-trips it.
#
#   cmake --preset default -B build/deploy -DSEAMTRACK_SENSOR_ONLY=ON
#   cmake --build build/deploy -j2 && (cd build/deploy && cpack -G DEB)
#
# Runtime dependencies: dpkg-shlibdeps computes them for a native build; for a
# cross build (no arm64 dpkg database here) the bookworm list below is used,
# and package-test.sh checks that it covers what dpkg-shlibdeps finds.

if(NOT PROJECT_IS_TOP_LEVEL)
  return()
endif()

set(seamtrack_deploy_dir ${PROJECT_SOURCE_DIR}/firmware/deploy)

# ---- install rules of the sensor component ----
# firmware/CMakeLists.txt installs seamtrackd, its unit and the example config
# (component `sensor`); cli/ installs seamtrack. Added here: the default
# config (a conffile) and the sensor model. The default config is the
# firmware's example with `sensor_model:` pointing at the packaged model.
set(seamtrack_model_path /usr/share/seamtrack/sensor.yaml)
install(FILES ${PROJECT_SOURCE_DIR}/testdata/sensor.yaml DESTINATION share/seamtrack COMPONENT sensor)
# The Wireshark dissector, in the folder Debian's wireshark-common loads Lua
# plugins from (`tshark -G folders`: "Global Lua Plugins",
# /usr/lib/x86_64-linux-gnu/wireshark/plugins on bookworm amd64).
if(CMAKE_LIBRARY_ARCHITECTURE)
  set(seamtrack_wireshark_plugins lib/${CMAKE_LIBRARY_ARCHITECTURE}/wireshark/plugins)
else()
  set(seamtrack_wireshark_plugins lib/wireshark/plugins)
endif()
install(FILES ${PROJECT_SOURCE_DIR}/net/wireshark/seamtrack.lua
        DESTINATION ${seamtrack_wireshark_plugins} COMPONENT sensor)
set(seamtrack_example_config ${seamtrack_deploy_dir}/seamtrackd.yaml)
set(seamtrack_conffiles "")
if(EXISTS ${seamtrack_example_config})
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${seamtrack_example_config})
  file(READ ${seamtrack_example_config} seamtrack_config_text)
  string(REGEX REPLACE "(^|\n)sensor_model:[^\n]*" "\\1sensor_model: ${seamtrack_model_path}"
         seamtrack_config_text "${seamtrack_config_text}")
  file(WRITE ${PROJECT_BINARY_DIR}/deb/seamtrackd.yaml "${seamtrack_config_text}")
  # Absolute: dpkg and the unit look in /etc whatever the prefix (for a staged
  # `cmake --install`, use DESTDIR).
  install(FILES ${PROJECT_BINARY_DIR}/deb/seamtrackd.yaml DESTINATION /etc/seamtrack COMPONENT sensor)
  string(APPEND seamtrack_conffiles "/etc/seamtrack/seamtrackd.yaml\n")
endif()

# ---- the Debian package ----
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  set(seamtrack_deb_arch arm64)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|amd64|AMD64)$")
  set(seamtrack_deb_arch amd64)
else()
  message(STATUS "SeamtrackPackaging: no Debian architecture for '${CMAKE_SYSTEM_PROCESSOR}'; no package")
  return()
endif()

# Maintainer scripts and the conffiles list, generated into the build tree.
set(seamtrack_deb_dir ${PROJECT_BINARY_DIR}/deb)
file(MAKE_DIRECTORY ${seamtrack_deb_dir})
file(WRITE ${seamtrack_deb_dir}/conffiles "${seamtrack_conffiles}")
file(WRITE ${seamtrack_deb_dir}/postinst [=[#!/bin/sh
# seamtrack-sensor postinst: the system user, and no surprise start.
set -e
if [ "$1" = configure ]; then
  if ! getent passwd seamtrack >/dev/null; then
    useradd --system --user-group --no-create-home --home-dir /nonexistent \
      --shell /usr/sbin/nologin --comment "seamtrack sensor daemon" seamtrack
  fi
  if [ -d /run/systemd/system ]; then
    systemctl daemon-reload || true
    # Started only by the integrator (systemctl enable --now seamtrackd); an
    # upgrade brings an enabled daemon back up on the new binary.
    if [ -n "$2" ] && systemctl --quiet is-enabled seamtrackd.service 2>/dev/null; then
      systemctl restart seamtrackd.service || true
    fi
  fi
fi
exit 0
]=])
file(WRITE ${seamtrack_deb_dir}/prerm [=[#!/bin/sh
# seamtrack-sensor prerm: stop the daemon before its files go away.
set -e
case "$1" in
  remove|upgrade|deconfigure)
    if [ -d /run/systemd/system ]; then
      systemctl stop seamtrackd.service || true
    fi ;;
esac
exit 0
]=])
file(WRITE ${seamtrack_deb_dir}/postrm [=[#!/bin/sh
# seamtrack-sensor postrm: forget the unit; the user `seamtrack` stays (its
# uid may own logs or data), as Debian does for system users.
set -e
case "$1" in
  remove|purge)
    if [ -d /run/systemd/system ]; then
      systemctl daemon-reload || true
    fi ;;
esac
if [ "$1" = purge ]; then
  rmdir /etc/seamtrack 2>/dev/null || true
fi
exit 0
]=])
file(CHMOD ${seamtrack_deb_dir}/postinst ${seamtrack_deb_dir}/prerm ${seamtrack_deb_dir}/postrm
     PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)

# Bookworm's runtime packages for what seamtrackd and seamtrack link (the same
# names on amd64 and arm64). Used where dpkg-shlibdeps cannot run (cross);
# -DSEAMTRACK_DEB_BOOKWORM_DEPENDS=... overrides it. Written to the build
# tree for package-test.sh, which checks it against dpkg-shlibdeps.
if(NOT DEFINED SEAMTRACK_DEB_BOOKWORM_DEPENDS)
  set(SEAMTRACK_DEB_BOOKWORM_DEPENDS
      "libc6, libgcc-s1, libstdc++6, libyaml-cpp0.7, libopencv-core406, libopencv-imgproc406, libopencv-imgcodecs406, libaravis-0.8-0, libglib2.0-0")
endif()
file(WRITE ${seamtrack_deb_dir}/bookworm-depends "${SEAMTRACK_DEB_BOOKWORM_DEPENDS}\n")

set(CPACK_PACKAGE_NAME seamtrack)
set(CPACK_PACKAGE_VENDOR "seamtrack")
set(CPACK_PACKAGE_CONTACT "seamtrack maintainers <seamtrack@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Laser-line seam-tracking sensor: daemon, CLI, systemd unit")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_DIRECTORY ${PROJECT_BINARY_DIR}/packages)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_WARN_ON_ABSOLUTE_INSTALL_DESTINATION OFF)
set(CPACK_COMPONENTS_ALL sensor)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_DEBIAN_SENSOR_PACKAGE_NAME seamtrack-sensor)
set(CPACK_DEBIAN_SENSOR_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE ${seamtrack_deb_arch})
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
string(CONCAT CPACK_COMPONENT_SENSOR_DESCRIPTION
    "seamtrackd (the sensor daemon: trigger, acquisition, vision, result over UDP), the seamtrack\n"
    "command-line tool with its sensor-side subcommands, the systemd unit, a default config and\n"
    "the default sensor model. Installing does not start the daemon: edit\n"
    "/etc/seamtrack/seamtrackd.yaml, then systemctl enable --now seamtrackd.")
set(CPACK_DEBIAN_SENSOR_PACKAGE_CONTROL_EXTRA
    ${seamtrack_deb_dir}/postinst ${seamtrack_deb_dir}/prerm ${seamtrack_deb_dir}/postrm)
if(seamtrack_conffiles)
  list(APPEND CPACK_DEBIAN_SENSOR_PACKAGE_CONTROL_EXTRA ${seamtrack_deb_dir}/conffiles)
endif()
set(CPACK_DEBIAN_SENSOR_PACKAGE_CONTROL_STRICT_PERMISSION ON)
if(CMAKE_CROSSCOMPILING)
  set(CPACK_DEBIAN_SENSOR_PACKAGE_SHLIBDEPS OFF)
  set(CPACK_DEBIAN_SENSOR_PACKAGE_DEPENDS "${SEAMTRACK_DEB_BOOKWORM_DEPENDS}, passwd")
else()
  set(CPACK_DEBIAN_SENSOR_PACKAGE_SHLIBDEPS ON)
  set(CPACK_DEBIAN_SENSOR_PACKAGE_DEPENDS "passwd")
endif()
include(CPack)

// The viewer's page (web/viewer.html), embedded at build time by cmake/embed_file.cmake.
#pragma once

namespace voxfuse::serve {
extern const char* const kViewerPage;
}

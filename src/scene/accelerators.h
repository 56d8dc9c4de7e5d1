// SPDX-License-Identifier: MIT
// Private: the factory that maps SceneOptions to an accelerator implementation.
#pragma once

#include <tritrace/scene/scene.h>

#include <memory>

namespace tritrace::detail {

std::unique_ptr<Accelerator> make_accelerator(const TriangleMesh& mesh,
                                              const SceneOptions& options);

} // namespace tritrace::detail

// SPDX-License-Identifier: MIT
// The ray-triangle kernels by name, for code that picks one at run time.
#pragma once

#include <tritrace/geometry/kernel_moller.h>
#include <tritrace/geometry/kernel_seed.h>
#include <tritrace/geometry/kernel_watertight.h>

#include <optional>
#include <string_view>

namespace tritrace {

/// Which ray-triangle test an accelerator uses. Watertight is the default everywhere: it is the
/// only one that never lets a ray through a shared edge or vertex.
enum class KernelKind { Watertight, Moller, Seed };

/// "watertight", "moller" or "seed".
constexpr std::string_view to_string(KernelKind k) noexcept {
    switch (k) {
    case KernelKind::Watertight:
        return "watertight";
    case KernelKind::Moller:
        return "moller";
    case KernelKind::Seed:
        return "seed";
    }
    return "?";
}
/// The inverse of to_string(); nullopt for an unknown name.
constexpr std::optional<KernelKind> parse_kernel_kind(std::string_view s) noexcept {
    for (KernelKind k : {KernelKind::Watertight, KernelKind::Moller, KernelKind::Seed})
        if (s == to_string(k))
            return k;
    return std::nullopt;
}

} // namespace tritrace

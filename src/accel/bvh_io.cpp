// SPDX-License-Identifier: MIT
// Bvh::save and Bvh::load: a versioned binary image of the nodes and packets.
#include <tritrace/accel/bvh.h>
#include <tritrace/core/file.h>
#include <tritrace/core/hash.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <limits>

namespace tritrace {

namespace {

constexpr char kMagic[8] = {'T', 'T', 'B', 'V', 'H', '8', 'W', '4'};
// 2 (2026-12-20): the payload's hash. 3 (the same day): inner references as node offsets
// (NodeRef::inner). Older files are refused ("rebuild it"); --bvh-cache rebuilds them.
constexpr std::uint32_t kVersion = 3;
constexpr std::uint32_t kLittle = 0x01020304u; // stored natively: reads back the same only on a
                                               // machine of the same byte order

struct FileHeader {
    char magic[8];
    std::uint32_t version;
    std::uint32_t byte_order;
    std::uint64_t mesh_hash;
    std::uint64_t node_count;
    std::uint64_t packet_count;
    std::uint32_t triangle_count;
    std::uint32_t root;
    std::uint32_t node_bytes;
    std::uint32_t packet_bytes;
    std::uint64_t payload_hash; // hash_bytes of the nodes and packets that follow
};
static_assert(sizeof(FileHeader) == 64);

} // namespace

Expected<void> Bvh::save(const std::string& path) const {
    FileHeader h{};
    std::memcpy(h.magic, kMagic, 8);
    h.version = kVersion;
    h.byte_order = kLittle;
    h.mesh_hash = mesh_hash_;
    h.node_count = nodes_.size();
    h.packet_count = packets_.size();
    h.triangle_count = triangle_count_;
    h.root = root_.bits;
    h.node_bytes = sizeof(Bvh8Node);
    h.packet_bytes = sizeof(TriPacket4);
    std::vector<std::uint8_t> buf(sizeof h + nodes_.size() * sizeof(Bvh8Node) +
                                  packets_.size() * sizeof(TriPacket4));
    std::uint8_t* p = buf.data();
    std::memcpy(p, &h, sizeof h);
    p += sizeof h;
    if (!nodes_.empty())
        std::memcpy(p, nodes_.data(), nodes_.size() * sizeof(Bvh8Node));
    p += nodes_.size() * sizeof(Bvh8Node);
    if (!packets_.empty())
        std::memcpy(p, packets_.data(), packets_.size() * sizeof(TriPacket4));
    h.payload_hash = hash_bytes(buf.data() + sizeof h, buf.size() - sizeof h);
    std::memcpy(buf.data(), &h, sizeof h);
    return write_file_atomically(path, buf);
}

Expected<Bvh> Bvh::load(const std::string& path, const TriangleMesh& mesh) {
    auto bytes = read_file(path);
    if (!bytes)
        return bytes.error();
    const LargeVector<char>& b = *bytes;
    FileHeader h;
    if (b.size() < sizeof h)
        return Error{path, 0, 0, "too short for a BVH file"};
    std::memcpy(&h, b.data(), sizeof h);
    if (std::memcmp(h.magic, kMagic, 8) != 0)
        return Error{path, 0, 0, "not a tritrace BVH file (bad magic)"};
    if (h.version != kVersion)
        return Error{path, 0, 0,
                     "BVH file version " + std::to_string(h.version) + ", expected " +
                         std::to_string(kVersion) + ": rebuild it"};
    if (h.byte_order != kLittle || h.node_bytes != sizeof(Bvh8Node) ||
        h.packet_bytes != sizeof(TriPacket4))
        return Error{path, 0, 0, "BVH file was written by a machine with another layout"};
    const std::uint64_t payload = b.size() - sizeof h;
    if (h.node_count > payload / sizeof(Bvh8Node) ||
        h.packet_count > payload / sizeof(TriPacket4) ||
        h.node_count * sizeof(Bvh8Node) + h.packet_count * sizeof(TriPacket4) != payload)
        return Error{path, 0, 0, "BVH file size does not match its header"};
    if (h.triangle_count != mesh.triangle_count() || h.mesh_hash != mesh_hash(mesh))
        return Error{path, 0, 0, "BVH file was built for another mesh (hash mismatch)"};
    // The checks below keep traversal in bounds, but a damaged box or vertex inside them would
    // give wrong hits without a word.
    if (hash_bytes(b.data() + sizeof h, payload) != h.payload_hash)
        return Error{path, 0, 0, "BVH file is damaged (its nodes and packets fail their checksum)"};
    Bvh out;
    out.nodes_.resize(h.node_count);
    out.packets_.resize(h.packet_count);
    const char* p = b.data() + sizeof h;
    if (h.node_count)
        std::memcpy(out.nodes_.data(), p, h.node_count * sizeof(Bvh8Node));
    p += h.node_count * sizeof(Bvh8Node);
    if (h.packet_count)
        std::memcpy(out.packets_.data(), p, h.packet_count * sizeof(TriPacket4));
    out.root_ = NodeRef{h.root};
    out.mesh_hash_ = h.mesh_hash;
    out.triangle_count_ = h.triangle_count;
    out.left_out_ = kUnknown; // refit() looks for them
    // Check every reference, so a corrupt file cannot make traversal read out of bounds.
    // An inner reference must be a whole node's offset (NodeRef::inner) inside the array.
    auto valid_inner = [&](NodeRef r) {
        return r.bits % NodeRef::kNodeScale == 0 && r.node() < h.node_count;
    };
    auto valid_ref = [&](NodeRef r, std::size_t parent) {
        if (r.empty())
            return true;
        if (r.is_leaf())
            return std::uint64_t(r.first_packet()) + r.packet_count() <= h.packet_count;
        return valid_inner(r) && r.node() > parent; // children after parents: no cycles
    };
    if (!(out.root_.empty() || out.root_.is_leaf() || valid_inner(out.root_)) ||
        (out.root_.is_leaf() && !valid_ref(out.root_, 0)))
        return Error{path, 0, 0, "BVH file has a bad root"};
    // An empty slot needs the empty box (lo = +inf, hi = -inf, as the builder writes it), which
    // no ray enters: a ray entering it would follow the empty reference.
    auto empty_box = [](const Bvh8Node& n, int i) {
        for (int axis = 0; axis < 3; ++axis)
            if (!(n.lo(axis, i) == std::numeric_limits<float>::infinity() &&
                  n.hi(axis, i) == -std::numeric_limits<float>::infinity()))
                return false;
        return true;
    };
    for (std::size_t i = 0; i < out.nodes_.size(); ++i)
        for (int k = 0; k < 8; ++k) {
            const NodeRef& c = out.nodes_[i].child[k];
            if (!valid_ref(c, i))
                return Error{path, 0, 0,
                             "BVH file has a bad child reference in node " + std::to_string(i)};
            if (c.empty() && !empty_box(out.nodes_[i], k))
                return Error{path, 0, 0,
                             "BVH file has a box for an empty child in node " + std::to_string(i)};
        }
    // The traversal stack holds 7 entries per level; the builder keeps trees far shallower.
    std::vector<std::uint16_t> depth(out.nodes_.size(), 0);
    for (std::size_t i = 0; i < out.nodes_.size(); ++i)
        for (const NodeRef& c : out.nodes_[i].child)
            if (!c.empty() && !c.is_leaf()) {
                depth[c.node()] = std::max<std::uint16_t>(depth[c.node()], depth[i] + 1);
                if (depth[c.node()] > 128)
                    return Error{path, 0, 0, "BVH file tree is too deep"};
            }
    for (const TriPacket4& pk : out.packets_)
        for (std::uint32_t prim : pk.prim)
            if (prim != kInvalidPrim && prim >= h.triangle_count)
                return Error{path, 0, 0, "BVH file references a triangle beyond the mesh"};
    out.update_traversal_hints();
    return out;
}

} // namespace tritrace

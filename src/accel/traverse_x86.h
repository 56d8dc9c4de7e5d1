// SPDX-License-Identifier: MIT
// Private: per-ray registers and the 4-wide watertight packet test, shared by the AVX2 and
// AVX-512 traversal files. Included inside their anonymous namespace, after traverse_impl.h.

/// set_shear's choice for each outcome of its comparisons (bit 0: ax > ay, bit 1: ax > az,
/// bit 2: ay > az) and each set of direction sign bits (bits 3-5): {kx, ky, kz, kz}, the
/// vpermilps control that gathers (dir[kx], dir[ky], dir[kz], dir[kz]). (A sign bit differs from
/// set_shear's dir[kz] < 0 only for -0, and dir[kz] is the longest component, never 0 here.)
struct ShearPerm {
    alignas(16) std::int32_t k[4];
    std::ptrdiff_t off[4]; ///< RayPre::off: 16 k (and padding)
};
struct ShearPerms {
    ShearPerm e[64];
};
constexpr ShearPerms make_shear_perms() {
    ShearPerms t{};
    for (int i = 0; i < 64; ++i) {
        const bool x_gt_y = i & 1, x_gt_z = i & 2, y_gt_z = i & 4;
        const int kz = x_gt_y ? (x_gt_z ? 0 : 2) : (y_gt_z ? 1 : 2);
        int kx = kz == 2 ? 0 : kz + 1, ky = kx == 2 ? 0 : kx + 1;
        if ((i >> (3 + kz)) & 1) {
            const int k = kx;
            kx = ky;
            ky = k;
        }
        t.e[i] = {{kx, ky, kz, kz}, {16 * kx, 16 * ky, 16 * kz, 0}};
    }
    return t;
}
inline constexpr ShearPerms kShearPerms = make_shear_perms();

/// setup_ray() in SSE registers: the same bits (the inverse directions are IEEE divisions and
/// products lane by lane, the rest is copied or chosen exactly as there) in about 50 fewer
/// instructions: the set-up of every single-ray walk, 8-ray packet and stream ray on the x86
/// paths (single primary rays +5-8%, measured interleaved). Each 16-byte store also writes the
/// first float of the next field, so the fields are written in order.
inline bool setup_ray_sse(const float r[8], RayPre& p) {
    static_assert(offsetof(RayPre, dir) == offsetof(RayPre, org) + 12 &&
                  offsetof(RayPre, inv) == offsetof(RayPre, dir) + 12 &&
                  offsetof(RayPre, inv_near) == offsetof(RayPre, inv) + 12 &&
                  offsetof(RayPre, inv_far) == offsetof(RayPre, inv_near) + 12 &&
                  offsetof(RayPre, near_off) == offsetof(RayPre, inv_far) + 12 &&
                  offsetof(RayPre, sx) == offsetof(RayPre, kx) + 12 &&
                  offsetof(RayPre, t_min) == offsetof(RayPre, sx) + 12);
    const __m128 o = _mm_loadu_ps(r);     // org, t_min
    const __m128 d = _mm_loadu_ps(r + 4); // dir, t_max
    const __m128 zero = _mm_setzero_ps();
    const int finite = _mm_movemask_ps(
        _mm_and_ps(_mm_cmpeq_ps(_mm_sub_ps(o, o), zero), _mm_cmpeq_ps(_mm_sub_ps(d, d), zero)));
    const __m128 sign = _mm_set1_ps(-0.0f), tiny = _mm_set1_ps(1e-30f);
    const int short_dir =
        _mm_movemask_ps(_mm_cmplt_ps(_mm_andnot_ps(sign, d), _mm_set1_ps(kShortDirection)));
    p.t_min = r[3];
    p.t_max = r[7];
    if ((finite & 7) != 7 || (short_dir & 7) == 7 || !(p.t_min <= p.t_max))
        return false;
    // 0 < |d| < 1e-30 becomes +-1e-30 with d's sign (+-0 stays: +-inf); near_off from the
    // sign bits.
    const __m128 clamped = _mm_blendv_ps(
        d, _mm_or_ps(_mm_and_ps(d, sign), tiny),
        _mm_and_ps(_mm_cmplt_ps(_mm_andnot_ps(sign, d), tiny), _mm_cmpneq_ps(d, zero)));
    const __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), clamped);
    _mm_storeu_ps(p.org, o);
    _mm_storeu_ps(p.dir, d);
    _mm_storeu_ps(p.inv, inv);
    _mm_storeu_ps(p.inv_near, _mm_mul_ps(inv, _mm_set1_ps(kSlackDown)));
    _mm_storeu_ps(p.inv_far, _mm_mul_ps(inv, _mm_set1_ps(kSlackUp)));
    const int neg = _mm_movemask_ps(d);
    p.near_off[0] = (neg & 1) << 3;
    p.near_off[1] = (neg & 2) << 2;
    p.near_off[2] = (neg & 4) << 1;
    // set_shear(p) by table: the comparisons lane by lane, the permuted direction by vpermilps
    // and sx, sy, sz by one division (the same IEEE quotients). set_shear's branches on the
    // dominant axis and its sign mispredicted for random directions, and its branch-free form
    // put about 20 dependent operations before the first leaf; this one is short and has no
    // branch (bench/ab.sh, single rays: diffuse +3..15%, primary +1..3%, shadow -1..+3%).
    const __m128 a = _mm_andnot_ps(sign, d);
    const int gt = _mm_movemask_ps(_mm_cmpgt_ps(_mm_shuffle_ps(a, a, _MM_SHUFFLE(3, 1, 0, 0)),
                                                _mm_shuffle_ps(a, a, _MM_SHUFFLE(3, 2, 2, 1)))) &
                   7;
    const ShearPerm& sp = kShearPerms.e[gt | (neg & 7) << 3];
    const __m128i ctrl = _mm_load_si128(reinterpret_cast<const __m128i*>(sp.k));
    const __m128 dk = _mm_permutevar_ps(d, ctrl);
    const __m128 q = _mm_div_ps(_mm_blend_ps(dk, _mm_set1_ps(1.0f), 0xC),
                                _mm_shuffle_ps(dk, dk, _MM_SHUFFLE(2, 2, 2, 2)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(&p.kx), ctrl); // kx, ky, kz (and sx, below)
    _mm_storeu_ps(&p.sx, q);                                   // sx, sy, sz (and t_min, below)
    p.t_min = r[3];
    _mm_storeu_si128(reinterpret_cast<__m128i*>(p.off),
                     _mm_load_si128(reinterpret_cast<const __m128i*>(sp.off)));
    p.off[2] = sp.off[2];
    return true;
}

struct X86PacketOps {
    static bool prepare(const float ray[8], RayPre& p) { return setup_ray_sse(ray, p); }

    /// What the packet test reads: the ray's permuted origin, shear and t_min.
    struct PacketRegs {
        __m128 okx, oky, okz, sx, sy, sz, tmin4;
    };
    struct RayRegs : PacketRegs {
        __m256 ox, oy, oz, nx, ny, nz, fx, fy, fz,
            tmin8; // n, f: inverse directions for entries, exits
    };

    static RayRegs setup(const RayPre& r) {
        RayRegs g;
        g.ox = _mm256_set1_ps(r.org[0]);
        g.oy = _mm256_set1_ps(r.org[1]);
        g.oz = _mm256_set1_ps(r.org[2]);
        // Robust rays (t_min < 0) use the plain inverse both ways and widen afterwards.
        const bool robust = r.t_min < 0;
        g.nx = _mm256_set1_ps(robust ? r.inv[0] : r.inv_near[0]);
        g.ny = _mm256_set1_ps(robust ? r.inv[1] : r.inv_near[1]);
        g.nz = _mm256_set1_ps(robust ? r.inv[2] : r.inv_near[2]);
        g.fx = _mm256_set1_ps(robust ? r.inv[0] : r.inv_far[0]);
        g.fy = _mm256_set1_ps(robust ? r.inv[1] : r.inv_far[1]);
        g.fz = _mm256_set1_ps(robust ? r.inv[2] : r.inv_far[2]);
        g.tmin8 = _mm256_set1_ps(r.t_min);
        g.okx = _mm_set1_ps(r.org[r.kx]);
        g.oky = _mm_set1_ps(r.org[r.ky]);
        g.okz = _mm_set1_ps(r.org[r.kz]);
        g.sx = _mm_set1_ps(r.sx);
        g.sy = _mm_set1_ps(r.sy);
        g.sz = _mm_set1_ps(r.sz);
        g.tmin4 = _mm_set1_ps(r.t_min);
        return g;
    }

    /// The 8-box slab test shared by both x86 paths; `Mask` turns the comparison into a bitmask
    /// (movemask on AVX2, a mask compare on AVX-512).
    template <bool Robust, typename Mask>
    static unsigned node_with(const Bvh8Node& n, const RayRegs& g, const RayPre& r, float t_max,
                              float dist[8], Mask&& to_mask) {
        const float* base = n.bounds;
        const __m256 inx = g.nx, iny = g.ny, inz = g.nz, ifx = g.fx, ify = g.fy, ifz = g.fz;
        const __m256 tnx =
            _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + r.near_off[0]), g.ox), inx);
        const __m256 tfx =
            _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 8 - r.near_off[0]), g.ox), ifx);
        const __m256 tny =
            _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 16 + r.near_off[1]), g.oy), iny);
        const __m256 tfy =
            _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 24 - r.near_off[1]), g.oy), ify);
        const __m256 tnz =
            _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 32 + r.near_off[2]), g.oz), inz);
        const __m256 tfz =
            _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 40 - r.near_off[2]), g.oz), ifz);
        __m256 e_near = _mm256_max_ps(_mm256_max_ps(tnx, tny), tnz);
        __m256 e_far = _mm256_min_ps(_mm256_min_ps(tfx, tfy), tfz);
        if constexpr (Robust) {
            const __m256 down = _mm256_set1_ps(kSlackDown), up = _mm256_set1_ps(kSlackUp);
            e_near = _mm256_min_ps(_mm256_mul_ps(e_near, down), _mm256_mul_ps(e_near, up));
            e_far = _mm256_max_ps(_mm256_mul_ps(e_far, down), _mm256_mul_ps(e_far, up));
        }
        const __m256 t_near = _mm256_max_ps(e_near, g.tmin8);
        const __m256 t_far = _mm256_min_ps(e_far, _mm256_set1_ps(t_max));
        _mm256_storeu_ps(dist, t_near);
        return to_mask(t_near, t_far);
    }

    static unsigned packet(const TriPacket4& p, const RayRegs& g, const RayPre& r, float t_max,
                           float t[4], float u[4], float v[4]) {
        return packet(p, g, r.off, t_max, t, u, v);
    }

    /// The watertight test on 4 lanes, operation for operation as in the scalar path; `off`:
    /// RayPre::off.
    static unsigned packet(const TriPacket4& p, const PacketRegs& g, const std::ptrdiff_t off[3],
                           float t_max, float t[4], float u[4], float v[4]) {
        // p.p[corner][axis] through the ray's byte offsets (no index arithmetic per packet).
        const char* base = reinterpret_cast<const char*>(p.p);
        auto at = [base](std::ptrdiff_t o) {
            return _mm_load_ps(reinterpret_cast<const float*>(base + o));
        };
        constexpr std::ptrdiff_t kCorner = sizeof p.p[0];
        const __m128 a_kx = _mm_sub_ps(at(off[0]), g.okx);
        const __m128 a_ky = _mm_sub_ps(at(off[1]), g.oky);
        const __m128 a_kz = _mm_sub_ps(at(off[2]), g.okz);
        const __m128 b_kx = _mm_sub_ps(at(kCorner + off[0]), g.okx);
        const __m128 b_ky = _mm_sub_ps(at(kCorner + off[1]), g.oky);
        const __m128 b_kz = _mm_sub_ps(at(kCorner + off[2]), g.okz);
        const __m128 c_kx = _mm_sub_ps(at(2 * kCorner + off[0]), g.okx);
        const __m128 c_ky = _mm_sub_ps(at(2 * kCorner + off[1]), g.oky);
        const __m128 c_kz = _mm_sub_ps(at(2 * kCorner + off[2]), g.okz);
        const __m128 ax = _mm_sub_ps(a_kx, _mm_mul_ps(g.sx, a_kz));
        const __m128 ay = _mm_sub_ps(a_ky, _mm_mul_ps(g.sy, a_kz));
        const __m128 bx = _mm_sub_ps(b_kx, _mm_mul_ps(g.sx, b_kz));
        const __m128 by = _mm_sub_ps(b_ky, _mm_mul_ps(g.sy, b_kz));
        const __m128 cx = _mm_sub_ps(c_kx, _mm_mul_ps(g.sx, c_kz));
        const __m128 cy = _mm_sub_ps(c_ky, _mm_mul_ps(g.sy, c_kz));
        __m128 U = _mm_sub_ps(_mm_mul_ps(cx, by), _mm_mul_ps(cy, bx));
        __m128 V = _mm_sub_ps(_mm_mul_ps(ax, cy), _mm_mul_ps(ay, cx));
        __m128 W = _mm_sub_ps(_mm_mul_ps(bx, ay), _mm_mul_ps(by, ax));
        const __m128 zero = _mm_setzero_ps();
        const __m128 any_zero = _mm_or_ps(_mm_or_ps(_mm_cmpeq_ps(U, zero), _mm_cmpeq_ps(V, zero)),
                                          _mm_cmpeq_ps(W, zero));
        // Lanes where the edge functions are not all of one sign (the ray passes outside).
        // Only the sign bits count (movemask): with no zero among them, they are the signs
        // of U, V and W, which makes this 3 operations; NaN lanes (unused ones) fail the t
        // test below either way.
        __m128 outside;
        if (const int zm = _mm_movemask_ps(any_zero)) {
            // Rare: an edge function is exactly 0 in float. Redo those lanes in double.
            alignas(16) float axs[4], ays[4], bxs[4], bys[4], cxs[4], cys[4], us[4], vs[4], ws[4];
            _mm_store_ps(axs, ax);
            _mm_store_ps(ays, ay);
            _mm_store_ps(bxs, bx);
            _mm_store_ps(bys, by);
            _mm_store_ps(cxs, cx);
            _mm_store_ps(cys, cy);
            _mm_store_ps(us, U);
            _mm_store_ps(vs, V);
            _mm_store_ps(ws, W);
            for (int l = 0; l < 4; ++l)
                if (zm & (1 << l))
                    edge_functions_double(axs[l], ays[l], bxs[l], bys[l], cxs[l], cys[l], us[l],
                                          vs[l], ws[l]);
            U = _mm_load_ps(us);
            V = _mm_load_ps(vs);
            W = _mm_load_ps(ws);

            const __m128 neg = _mm_or_ps(_mm_or_ps(_mm_cmplt_ps(U, zero), _mm_cmplt_ps(V, zero)),
                                         _mm_cmplt_ps(W, zero));
            const __m128 pos = _mm_or_ps(_mm_or_ps(_mm_cmpgt_ps(U, zero), _mm_cmpgt_ps(V, zero)),
                                         _mm_cmpgt_ps(W, zero));
            outside = _mm_and_ps(neg, pos);
        } else {
            outside = _mm_or_ps(_mm_xor_ps(U, V), _mm_xor_ps(U, W));
        }
        // No early return where every lane is outside (most packets): about 4 in 10 packets a
        // diffuse or shadow ray tests pass the edges, so a jump on it is a coin the predictor
        // loses, on the walk's critical path; the division costs less. (Single rays, against
        // the early return: diffuse +3..8%, shadow +1..9%, camera rays -2..0%; bench/ab.sh,
        // docs/benchmarks.md.)
        const __m128 det = _mm_add_ps(_mm_add_ps(U, V), W);
        const __m128 T = _mm_add_ps(_mm_add_ps(_mm_mul_ps(U, _mm_mul_ps(g.sz, a_kz)),
                                               _mm_mul_ps(V, _mm_mul_ps(g.sz, b_kz))),
                                    _mm_mul_ps(W, _mm_mul_ps(g.sz, c_kz)));
        const __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), det);
        const __m128 tt = _mm_mul_ps(T, inv);
        const __m128 abs_det = _mm_andnot_ps(_mm_set1_ps(-0.0f), det); // 0 < |det| < inf
        __m128 ok = _mm_andnot_ps(outside,
                                  _mm_and_ps(_mm_cmpgt_ps(abs_det, zero),
                                             _mm_cmplt_ps(abs_det, _mm_set1_ps(__builtin_inff()))));
        ok = _mm_and_ps(
            ok, _mm_and_ps(_mm_cmpge_ps(tt, g.tmin4), _mm_cmple_ps(tt, _mm_set1_ps(t_max))));
        const unsigned mask = static_cast<unsigned>(_mm_movemask_ps(ok));
        if (mask) {
            _mm_storeu_ps(t, tt);
            _mm_storeu_ps(u, _mm_mul_ps(V, inv));
            _mm_storeu_ps(v, _mm_mul_ps(W, inv));
        }
        return mask;
    }
};

// ---- 8-ray packets --------------------------------------------------------------------------
// For coherent closest-hit rays (same direction octant, same watertight permutation, t_min >=
// 0): one walk for eight rays, each node's eight boxes tested against all eight rays, each
// triangle against all eight. Every ray's box tests and triangle tests are the single-ray ones,
// operation for operation, so closest hits are identical to the single-ray path (ties still go
// to the lower id). (Any-hit rays run faster as streams, below.) (Testing each ray against the 8
// boxes and transposing the 8x8 hit bits was tried: 30% slower than this child-by-child loop.)

struct Packet8 {
    __m256 ox, oy, oz, nx, ny, nz, fx, fy, fz, tmin;
    __m256 okx, oky, okz, sx, sy, sz;
    __m256 dx, dy, dz, ix, iy, iz, tmax; // directions, their inverses (setup_ray's inv), t_max
    int near_off[3];
    int kx, ky, kz;
};

/// Eight rays field by field: lane l of out[f] is float f of *rays[l] (origin, t_min,
/// direction, t_max), by an 8x8 transpose in registers.
inline void load_rays8(const Ray* const rays[8], __m256 out[8]) {
    static_assert(sizeof(Ray) == 8 * sizeof(float));
    __m256 r[8], t[8], q[8];
    for (int i = 0; i < 8; ++i)
        r[i] = _mm256_loadu_ps(reinterpret_cast<const float*>(rays[i]));
    for (int i = 0; i < 4; ++i) { // rays 2i, 2i+1 interleaved: fields 0,1,4,5 and 2,3,6,7
        t[2 * i] = _mm256_unpacklo_ps(r[2 * i], r[2 * i + 1]);
        t[2 * i + 1] = _mm256_unpackhi_ps(r[2 * i], r[2 * i + 1]);
    }
    for (int i = 0; i < 2; ++i) { // rays 4i..4i+3: fields k | k+4 for k = 0..3
        q[4 * i + 0] = _mm256_shuffle_ps(t[4 * i], t[4 * i + 2], _MM_SHUFFLE(1, 0, 1, 0));
        q[4 * i + 1] = _mm256_shuffle_ps(t[4 * i], t[4 * i + 2], _MM_SHUFFLE(3, 2, 3, 2));
        q[4 * i + 2] = _mm256_shuffle_ps(t[4 * i + 1], t[4 * i + 3], _MM_SHUFFLE(1, 0, 1, 0));
        q[4 * i + 3] = _mm256_shuffle_ps(t[4 * i + 1], t[4 * i + 3], _MM_SHUFFLE(3, 2, 3, 2));
    }
    for (int k = 0; k < 4; ++k) {
        out[k] = _mm256_permute2f128_ps(q[k], q[4 + k], 0x20);
        out[k + 4] = _mm256_permute2f128_ps(q[k], q[4 + k], 0x31);
    }
}

/// Lanes where |d| < kShortDirection (setup_ray's refusal of short directions).
inline unsigned short_axis8(__m256 d) {
    return static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(
        _mm256_andnot_ps(_mm256_set1_ps(-0.0f), d), _mm256_set1_ps(kShortDirection), _CMP_LT_OQ)));
}

/// setup_ray's validity of eight rays from load_rays8, lane by lane (bit l: ray l): finite
/// origin and direction, t_min <= t_max, a direction not shorter than kShortDirection.
inline unsigned valid_rays8(const __m256 f[8]) {
    const __m256 zero = _mm256_setzero_ps();
    auto finite = [&](__m256 x) {
        return static_cast<unsigned>(
            _mm256_movemask_ps(_mm256_cmp_ps(_mm256_sub_ps(x, x), zero, _CMP_EQ_OQ)));
    };
    return finite(f[0]) & finite(f[1]) & finite(f[2]) & finite(f[4]) & finite(f[5]) & finite(f[6]) &
           static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(f[3], f[7], _CMP_LE_OQ))) &
           ~(short_axis8(f[4]) & short_axis8(f[5]) & short_axis8(f[6]));
}

/// setup_ray's inverse lane by lane: 0 < |d| < 1e-30 clamped to 1e-30 with d's sign, +-0 gives
/// +-inf (IEEE division, so the same bits).
inline __m256 inverse8(__m256 d) {
    const __m256 sign = _mm256_set1_ps(-0.0f), tiny = _mm256_set1_ps(1e-30f);
    const __m256 clamp = _mm256_and_ps(_mm256_cmp_ps(_mm256_andnot_ps(sign, d), tiny, _CMP_LT_OQ),
                                       _mm256_cmp_ps(d, _mm256_setzero_ps(), _CMP_NEQ_UQ));
    return _mm256_div_ps(_mm256_set1_ps(1.0f),
                         _mm256_blendv_ps(d, _mm256_or_ps(_mm256_and_ps(d, sign), tiny), clamp));
}

/// rays[0..8) field by field.
inline void load_rays8(const Ray* rays, __m256 out[8]) {
    const Ray* const p[8] = {rays,     rays + 1, rays + 2, rays + 3,
                             rays + 4, rays + 5, rays + 6, rays + 7};
    load_rays8(p, out);
}

/// Loads and sets up eight consecutive rays, lane by lane with the bits of setup_ray (IEEE
/// divisions and products, the same choices); false unless all eight are valid, have t_min >=
/// 0 and share the direction octant and the watertight test's permutation. (In vector lanes:
/// the same set-up ray by ray took about 40% of the AVX2 path's coherent batches.)
inline bool make_packet8(const Ray* rays, Packet8& P) {
    __m256 f[8];
    load_rays8(rays, f);
    P.ox = f[0];
    P.oy = f[1];
    P.oz = f[2];
    P.tmin = f[3];
    const __m256 dx = P.dx = f[4];
    const __m256 dy = P.dy = f[5];
    const __m256 dz = P.dz = f[6];
    P.tmax = f[7];
    const __m256 zero = _mm256_setzero_ps();
    auto bits = [](__m256 m) { return static_cast<unsigned>(_mm256_movemask_ps(m)); };
    const unsigned valid =
        valid_rays8(f) & bits(_mm256_cmp_ps(P.tmin, zero, _CMP_GE_OQ)) &
        ~(bits(_mm256_cmp_ps(dx, zero, _CMP_EQ_OQ)) | bits(_mm256_cmp_ps(dy, zero, _CMP_EQ_OQ)) |
          bits(_mm256_cmp_ps(dz, zero, _CMP_EQ_OQ))); // (the hull test is not NaN-safe)
    if (valid != 0xFFu)
        return false;
    const unsigned neg[3] = {bits(dx), bits(dy), bits(dz)}; // sign bits
    for (int k = 0; k < 3; ++k)
        if (neg[k] != 0 && neg[k] != 0xFFu)
            return false;
    const __m256 sign = _mm256_set1_ps(-0.0f);
    const __m256 ax = _mm256_andnot_ps(sign, dx), ay = _mm256_andnot_ps(sign, dy),
                 az = _mm256_andnot_ps(sign, dz);
    const unsigned xy = bits(_mm256_cmp_ps(ax, ay, _CMP_GT_OQ)),
                   xz = bits(_mm256_cmp_ps(ax, az, _CMP_GT_OQ)),
                   yz = bits(_mm256_cmp_ps(ay, az, _CMP_GT_OQ));
    const unsigned z0 = xy & xz, z1 = ~xy & yz & 0xFFu; // set_shear's choice of kz, lane by lane
    const int kz = z0 == 0xFFu ? 0 : z1 == 0xFFu ? 1 : (z0 | z1) == 0 ? 2 : -1;
    if (kz < 0)
        return false;
    P.kz = kz;
    P.kx = kz == 2 ? 0 : kz + 1;
    P.ky = P.kx == 2 ? 0 : P.kx + 1;
    if (neg[kz]) {
        const int k = P.kx;
        P.kx = P.ky;
        P.ky = k;
    }
    for (int k = 0; k < 3; ++k)
        P.near_off[k] = neg[k] ? 8 : 0;
    const __m256 one = _mm256_set1_ps(1.0f);
    P.ix = inverse8(dx);
    P.iy = inverse8(dy);
    P.iz = inverse8(dz);
    const __m256 down = _mm256_set1_ps(kSlackDown), up = _mm256_set1_ps(kSlackUp);
    P.nx = _mm256_mul_ps(P.ix, down);
    P.ny = _mm256_mul_ps(P.iy, down);
    P.nz = _mm256_mul_ps(P.iz, down);
    P.fx = _mm256_mul_ps(P.ix, up);
    P.fy = _mm256_mul_ps(P.iy, up);
    P.fz = _mm256_mul_ps(P.iz, up);
    auto pick = [](int k, __m256 x, __m256 y, __m256 z) { return k == 0 ? x : k == 1 ? y : z; };
    const __m256 dkz = pick(P.kz, dx, dy, dz);
    P.sx = _mm256_div_ps(pick(P.kx, dx, dy, dz), dkz);
    P.sy = _mm256_div_ps(pick(P.ky, dx, dy, dz), dkz);
    P.sz = _mm256_div_ps(one, dkz);
    P.okx = pick(P.kx, P.ox, P.oy, P.oz);
    P.oky = pick(P.ky, P.ox, P.oy, P.oz);
    P.okz = pick(P.kz, P.ox, P.oy, P.oz);
    return true;
}

/// The largest and smallest lanes of `v`.
inline float lane_max8(__m256 v) {
    v = _mm256_max_ps(v, _mm256_permute2f128_ps(v, v, 1));
    v = _mm256_max_ps(v, _mm256_shuffle_ps(v, v, _MM_SHUFFLE(1, 0, 3, 2)));
    v = _mm256_max_ps(v, _mm256_shuffle_ps(v, v, _MM_SHUFFLE(2, 3, 0, 1)));
    return _mm256_cvtss_f32(v);
}
inline float lane_min8(__m256 v) {
    v = _mm256_min_ps(v, _mm256_permute2f128_ps(v, v, 1));
    v = _mm256_min_ps(v, _mm256_shuffle_ps(v, v, _MM_SHUFFLE(1, 0, 3, 2)));
    v = _mm256_min_ps(v, _mm256_shuffle_ps(v, v, _MM_SHUFFLE(2, 3, 0, 1)));
    return _mm256_cvtss_f32(v);
}

/// Smallest lane of `v` where `active` is set (+inf when none).
inline float masked_min8(__m256 v, __m256 active) {
    return lane_min8(_mm256_blendv_ps(_mm256_set1_ps(__builtin_inff()), v, active));
}

struct PacketEntry {
    std::uint32_t ref;
    std::uint32_t mask;
    float dist;
};

/// A leaf's triangles against the rays of `P` in `mask` (bit l: ray l) by the single-ray
/// watertight arithmetic; bt/out_* hold each ray's best hit (ties to the lower id) and `best`
/// the same t in a register.
inline void packet8_leaf(const BvhView& bvh, std::uint32_t ref, const Packet8& P,
                         std::uint32_t mask, float bt[8], float out_u[8], float out_v[8],
                         std::uint32_t out_prim[8], __m256& best) {
    const std::uint32_t first = ref & ((1u << 27) - 1);
    const std::uint32_t count = ((ref >> 27) & 0xFu) + 1;
    for (std::uint32_t k = 0; k < count; ++k) {
        const TriPacket4& pk = bvh.packets[first + k];
        for (int tri = 0; tri < 4; ++tri) {
            const std::uint32_t prim = pk.prim[tri];
            if (prim == kInvalidPrim)
                continue;
            const __m256 a_kx = _mm256_sub_ps(_mm256_set1_ps(pk.p[0][P.kx][tri]), P.okx);
            const __m256 a_ky = _mm256_sub_ps(_mm256_set1_ps(pk.p[0][P.ky][tri]), P.oky);
            const __m256 a_kz = _mm256_sub_ps(_mm256_set1_ps(pk.p[0][P.kz][tri]), P.okz);
            const __m256 b_kx = _mm256_sub_ps(_mm256_set1_ps(pk.p[1][P.kx][tri]), P.okx);
            const __m256 b_ky = _mm256_sub_ps(_mm256_set1_ps(pk.p[1][P.ky][tri]), P.oky);
            const __m256 b_kz = _mm256_sub_ps(_mm256_set1_ps(pk.p[1][P.kz][tri]), P.okz);
            const __m256 c_kx = _mm256_sub_ps(_mm256_set1_ps(pk.p[2][P.kx][tri]), P.okx);
            const __m256 c_ky = _mm256_sub_ps(_mm256_set1_ps(pk.p[2][P.ky][tri]), P.oky);
            const __m256 c_kz = _mm256_sub_ps(_mm256_set1_ps(pk.p[2][P.kz][tri]), P.okz);
            const __m256 ax = _mm256_sub_ps(a_kx, _mm256_mul_ps(P.sx, a_kz));
            const __m256 ay = _mm256_sub_ps(a_ky, _mm256_mul_ps(P.sy, a_kz));
            const __m256 bx = _mm256_sub_ps(b_kx, _mm256_mul_ps(P.sx, b_kz));
            const __m256 by = _mm256_sub_ps(b_ky, _mm256_mul_ps(P.sy, b_kz));
            const __m256 cx = _mm256_sub_ps(c_kx, _mm256_mul_ps(P.sx, c_kz));
            const __m256 cy = _mm256_sub_ps(c_ky, _mm256_mul_ps(P.sy, c_kz));
            __m256 U = _mm256_sub_ps(_mm256_mul_ps(cx, by), _mm256_mul_ps(cy, bx));
            __m256 V = _mm256_sub_ps(_mm256_mul_ps(ax, cy), _mm256_mul_ps(ay, cx));
            __m256 W = _mm256_sub_ps(_mm256_mul_ps(bx, ay), _mm256_mul_ps(by, ax));
            const __m256 zero = _mm256_setzero_ps();
            const __m256 any_zero = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_EQ_OQ),
                                                              _mm256_cmp_ps(V, zero, _CMP_EQ_OQ)),
                                                 _mm256_cmp_ps(W, zero, _CMP_EQ_OQ));
            if (const unsigned zm = static_cast<unsigned>(_mm256_movemask_ps(any_zero)) & mask) {
                alignas(32) float axs[8], ays[8], bxs[8], bys[8], cxs[8], cys[8], us[8], vs[8],
                    ws[8];
                _mm256_store_ps(axs, ax);
                _mm256_store_ps(ays, ay);
                _mm256_store_ps(bxs, bx);
                _mm256_store_ps(bys, by);
                _mm256_store_ps(cxs, cx);
                _mm256_store_ps(cys, cy);
                _mm256_store_ps(us, U);
                _mm256_store_ps(vs, V);
                _mm256_store_ps(ws, W);
                for (int l = 0; l < 8; ++l)
                    if (zm & (1u << l))
                        edge_functions_double(axs[l], ays[l], bxs[l], bys[l], cxs[l], cys[l], us[l],
                                              vs[l], ws[l]);
                U = _mm256_load_ps(us);
                V = _mm256_load_ps(vs);
                W = _mm256_load_ps(ws);
            }
            const __m256 neg = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_LT_OQ),
                                                         _mm256_cmp_ps(V, zero, _CMP_LT_OQ)),
                                            _mm256_cmp_ps(W, zero, _CMP_LT_OQ));
            const __m256 pos = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_GT_OQ),
                                                         _mm256_cmp_ps(V, zero, _CMP_GT_OQ)),
                                            _mm256_cmp_ps(W, zero, _CMP_GT_OQ));
            const unsigned inside =
                ~static_cast<unsigned>(_mm256_movemask_ps(_mm256_and_ps(neg, pos))) & mask;
            if (!inside)
                continue;
            const __m256 det = _mm256_add_ps(_mm256_add_ps(U, V), W);
            const __m256 T =
                _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(U, _mm256_mul_ps(P.sz, a_kz)),
                                            _mm256_mul_ps(V, _mm256_mul_ps(P.sz, b_kz))),
                              _mm256_mul_ps(W, _mm256_mul_ps(P.sz, c_kz)));
            const __m256 inv = _mm256_div_ps(_mm256_set1_ps(1.0f), det);
            const __m256 tt = _mm256_mul_ps(T, inv);
            const __m256 abs_det = _mm256_andnot_ps(_mm256_set1_ps(-0.0f), det);
            const __m256 finite_det =
                _mm256_and_ps(_mm256_cmp_ps(abs_det, zero, _CMP_GT_OQ),
                              _mm256_cmp_ps(abs_det, _mm256_set1_ps(__builtin_inff()), _CMP_LT_OQ));
            const __m256 ok =
                _mm256_and_ps(finite_det, _mm256_and_ps(_mm256_cmp_ps(tt, P.tmin, _CMP_GE_OQ),
                                                        _mm256_cmp_ps(tt, best, _CMP_LE_OQ)));
            unsigned hits = static_cast<unsigned>(_mm256_movemask_ps(ok)) & inside;
            if (!hits)
                continue;
            alignas(32) float ts[8], us[8], vs[8];
            _mm256_store_ps(ts, tt);
            _mm256_store_ps(us, _mm256_mul_ps(V, inv));
            _mm256_store_ps(vs, _mm256_mul_ps(W, inv));
            while (hits) {
                const int l = __builtin_ctz(hits);
                hits &= hits - 1;
                if (ts[l] < bt[l] || (ts[l] == bt[l] && prim < out_prim[l])) {
                    bt[l] = ts[l];
                    out_u[l] = us[l];
                    out_v[l] = vs[l];
                    out_prim[l] = prim;
                }
            }
            best = _mm256_load_ps(bt);
        }
    }
}

/// The 8-ray walks' best hits before the walk: each ray's t bound in bt (and `best`, returned),
/// no hit yet.
inline __m256 start_best8(const float t_max[8], float bt[8], float out_u[8], float out_v[8],
                          std::uint32_t out_prim[8]) {
    for (int l = 0; l < 8; ++l) {
        bt[l] = t_max[l];
        out_u[l] = out_v[l] = 0;
        out_prim[l] = kInvalidPrim;
    }
    return _mm256_load_ps(bt);
}

/// ...and after it: t of each ray's hit, inf where it found none.
inline void finish_best8(const float bt[8], const std::uint32_t out_prim[8], float out_t[8]) {
    for (int l = 0; l < 8; ++l)
        out_t[l] = out_prim[l] == kInvalidPrim ? __builtin_inff() : bt[l];
}

inline void trace_packet8(const BvhView& bvh, const Packet8& P, const float t_max[8],
                          float out_t[8], float out_u[8], float out_v[8],
                          std::uint32_t out_prim[8]) {
    alignas(32) float bt[8];
    __m256 best = start_best8(t_max, bt, out_u, out_v, out_prim);
    PacketEntry stack[kStackSize];
    int sp = 0;
    std::uint32_t ref = bvh.root, mask = 0xFF;
    for (;;) {
        if (ref & kLeafBit) {
            packet8_leaf(bvh, ref, P, mask, bt, out_u, out_v, out_prim, best);
        } else {
            const Bvh8Node& node = node_at(bvh, ref);
            PacketEntry kids[8];
            int nk = 0;
            for (int c = 0; c < 8; ++c) {
                if (node.child[c].bits == kEmptyRef)
                    continue;
                const __m256 tnx = _mm256_mul_ps(
                    _mm256_sub_ps(_mm256_set1_ps(node.bounds[P.near_off[0] + c]), P.ox), P.nx);
                const __m256 tfx = _mm256_mul_ps(
                    _mm256_sub_ps(_mm256_set1_ps(node.bounds[8 - P.near_off[0] + c]), P.ox), P.fx);
                const __m256 tny = _mm256_mul_ps(
                    _mm256_sub_ps(_mm256_set1_ps(node.bounds[16 + P.near_off[1] + c]), P.oy), P.ny);
                const __m256 tfy = _mm256_mul_ps(
                    _mm256_sub_ps(_mm256_set1_ps(node.bounds[16 + 8 - P.near_off[1] + c]), P.oy),
                    P.fy);
                const __m256 tnz = _mm256_mul_ps(
                    _mm256_sub_ps(_mm256_set1_ps(node.bounds[32 + P.near_off[2] + c]), P.oz), P.nz);
                const __m256 tfz = _mm256_mul_ps(
                    _mm256_sub_ps(_mm256_set1_ps(node.bounds[32 + 8 - P.near_off[2] + c]), P.oz),
                    P.fz);
                const __m256 t_near =
                    _mm256_max_ps(_mm256_max_ps(_mm256_max_ps(tnx, tny), tnz), P.tmin);
                const __m256 t_far =
                    _mm256_min_ps(_mm256_min_ps(_mm256_min_ps(tfx, tfy), tfz), best);
                const __m256 hit = _mm256_cmp_ps(t_near, t_far, _CMP_LE_OQ);
                const unsigned m = static_cast<unsigned>(_mm256_movemask_ps(hit)) & mask;
                if (!m)
                    continue;
                const PacketEntry e{node.child[c].bits, m, masked_min8(t_near, hit)};
                int j = nk++; // nearest last
                while (j > 0 && kids[j - 1].dist < e.dist) {
                    kids[j] = kids[j - 1];
                    --j;
                }
                kids[j] = e;
            }
            if (nk > 0) {
                for (int i = 0; i + 1 < nk; ++i)
                    stack[sp++] = kids[i];
                ref = kids[nk - 1].ref;
                mask = kids[nk - 1].mask;
                continue;
            }
        }
        if (sp == 0)
            break;
        --sp;
        ref = stack[sp].ref;
        mask = stack[sp].mask;
    }
    finish_best8(bt, out_prim, out_t);
}

// ---- frustum walks ---------------------------------------------------------------------------
// Coherent closest-hit rays with a narrow beam (at most BvhView::beam_limit wide) walk the tree
// as one frustum: each node is tested once, against the interval hull of the rays' origins and
// inverse directions, widened four times as much as the single-ray test widens its own, so the
// walk visits every node that any of its rays would visit alone; leaves test each triangle
// against every ray with the single-ray arithmetic. A ray's closest hit is therefore the
// single-ray one bit for bit (the minimum over a superset of the same genuine hits, ties to the
// lower id). The AVX-512 file's 16-ray groups and the AVX2 file's 8-ray packets share the node
// test.

constexpr float kHullSlackDown = 1.0f - 1.0f / (1 << 18);
constexpr float kHullSlackUp = 1.0f + 1.0f / (1 << 18);

/// The interval hull of a group of rays (one octant): per axis the ranges of origins and of
/// inverse directions (setup_ray's `inv`), each bound broadcast; tmin the smallest t_min.
struct RayHull {
    __m256 o_lo[3], o_hi[3], i_lo[3], i_hi[3];
    float tmin;
};

/// Bit i set when child i's box can hold a hit of some ray of the hull in [tmin, t_max]
/// (`Mask` turns the comparison into a bitmask); near[i] is a lower bound of every ray's entry
/// distance.
template <typename Mask>
inline unsigned hull_node_with(const Bvh8Node& n, const RayHull& H, const int near_off[3],
                               float t_max, float near[8], Mask&& to_mask) {
    const __m256 down = _mm256_set1_ps(kHullSlackDown), up = _mm256_set1_ps(kHullSlackUp);
    __m256 e_near = _mm256_set1_ps(H.tmin), e_far = _mm256_set1_ps(t_max);
    for (int k = 0; k < 3; ++k) {
        const __m256 p = _mm256_load_ps(n.bounds + 16 * k + near_off[k]);
        const __m256 q = _mm256_load_ps(n.bounds + 16 * k + 8 - near_off[k]);
        // (plane - origin) * inverse over both ranges: the extreme products are at corners.
        const __m256 a1 = _mm256_sub_ps(p, H.o_hi[k]), a2 = _mm256_sub_ps(p, H.o_lo[k]);
        __m256 lo = _mm256_min_ps(
            _mm256_min_ps(_mm256_mul_ps(a1, H.i_lo[k]), _mm256_mul_ps(a1, H.i_hi[k])),
            _mm256_min_ps(_mm256_mul_ps(a2, H.i_lo[k]), _mm256_mul_ps(a2, H.i_hi[k])));
        const __m256 b1 = _mm256_sub_ps(q, H.o_hi[k]), b2 = _mm256_sub_ps(q, H.o_lo[k]);
        __m256 hi = _mm256_max_ps(
            _mm256_max_ps(_mm256_mul_ps(b1, H.i_lo[k]), _mm256_mul_ps(b1, H.i_hi[k])),
            _mm256_max_ps(_mm256_mul_ps(b2, H.i_lo[k]), _mm256_mul_ps(b2, H.i_hi[k])));
        lo = _mm256_min_ps(_mm256_mul_ps(lo, down), _mm256_mul_ps(lo, up));
        hi = _mm256_max_ps(_mm256_mul_ps(hi, down), _mm256_mul_ps(hi, up));
        e_near = _mm256_max_ps(e_near, lo);
        e_far = _mm256_min_ps(e_far, hi);
    }
    _mm256_storeu_ps(near, e_near);
    return to_mask(e_near, e_far);
}

/// The hull of a packet's rays.
inline RayHull make_hull8(const Packet8& P) {
    RayHull H;
    const __m256 org[3] = {P.ox, P.oy, P.oz}, inv[3] = {P.ix, P.iy, P.iz};
    for (int k = 0; k < 3; ++k) {
        H.o_lo[k] = _mm256_set1_ps(lane_min8(org[k]));
        H.o_hi[k] = _mm256_set1_ps(lane_max8(org[k]));
        H.i_lo[k] = _mm256_set1_ps(lane_min8(inv[k]));
        H.i_hi[k] = _mm256_set1_ps(lane_max8(inv[k]));
    }
    H.tmin = lane_min8(P.tmin);
    return H;
}

/// The width of a packet's beam where it leaves the scene, in units of BvhView::beam_limit
/// (+inf when frustum walks are off): the largest distance of an origin from the first ray's,
/// plus the largest distance of a unit direction from the first ray's times the distance
/// travelled (as the AVX-512 file's group_beam; approximate square roots: a heuristic only).
inline float beam8(const Packet8& P, const BvhView& bvh) {
    if (!(bvh.beam_limit > 0))
        return __builtin_inff();
    const __m256 d[3] = {P.dx, P.dy, P.dz}, o[3] = {P.ox, P.oy, P.oz};
    const __m256 len2 =
        _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(d[0], d[0]), _mm256_mul_ps(d[1], d[1])),
                      _mm256_mul_ps(d[2], d[2]));
    const __m256 rlen = _mm256_rsqrt_ps(len2);
    const __m256 sign = _mm256_set1_ps(-0.0f);
    auto from_first = [&](__m256 v) { // |v - v[0]| per lane
        const __m256 lo = _mm256_permute_ps(v, 0);
        return _mm256_andnot_ps(sign, _mm256_sub_ps(v, _mm256_permute2f128_ps(lo, lo, 0)));
    };
    __m256 width = _mm256_setzero_ps(), spread = _mm256_setzero_ps(), c2 = _mm256_setzero_ps();
    for (int k = 0; k < 3; ++k) {
        width = _mm256_max_ps(width, from_first(o[k]));
        spread = _mm256_max_ps(spread, from_first(_mm256_mul_ps(d[k], rlen)));
        const __m256 c = _mm256_sub_ps(o[k], _mm256_set1_ps(bvh.center[k]));
        c2 = _mm256_add_ps(c2, _mm256_mul_ps(c, c));
    }
    const __m256 reach =
        _mm256_min_ps(_mm256_mul_ps(P.tmax, _mm256_mul_ps(len2, rlen)),
                      _mm256_add_ps(_mm256_sqrt_ps(c2), _mm256_set1_ps(bvh.radius)));
    return (lane_max8(width) + lane_max8(spread) * lane_max8(reach)) / bvh.beam_limit;
}

/// The frustum walk shared by the 8-ray packets and the AVX-512 file's 16-ray groups: a
/// closest-hit walk of the hull's boxes, nearest child first, that pops only entries some ray
/// can still reach. `node_test(node, far, dist)` is hull_node_with for the packet's near
/// planes and mask; `leaf(ref, far)` tests a leaf against the rays and returns the new `far`,
/// the largest best t of any ray.
template <class NodeTest, class Leaf>
inline void walk_hull(const BvhView& bvh, float far, NodeTest&& node_test, Leaf&& leaf) {
    StackEntry stack[kStackSize];
    int sp = 0;
    std::uint32_t ref = bvh.root;
    for (;;) {
        if (ref & kLeafBit) {
            far = leaf(ref, far);
        } else {
            const Bvh8Node& node = node_at(bvh, ref);
            float dist[8];
            unsigned m = node_test(node, far, dist);
            if (m) {
                const int first = __builtin_ctz(m);
                m &= m - 1;
                if (!m) {
                    ref = node.child[first].bits;
                    continue;
                }
                push_far_to_near(stack, sp, node, dist, first, m);
                ref = stack[--sp].ref; // the nearest
                continue;
            }
        }
        for (;;) { // pop the next entry some ray can still reach
            if (sp == 0)
                return;
            const StackEntry& e = stack[--sp];
            if (e.dist <= far) {
                ref = e.ref;
                break;
            }
        }
    }
}

/// The frustum walk of eight coherent rays (as trace_packet8, whose results it gives bit for bit).
inline void trace_hull8(const BvhView& bvh, const Packet8& P, const RayHull& H,
                        const float t_max[8], float out_t[8], float out_u[8], float out_v[8],
                        std::uint32_t out_prim[8]) {
    alignas(32) float bt[8];
    __m256 best = start_best8(t_max, bt, out_u, out_v, out_prim);
    walk_hull(
        bvh, lane_max8(best),
        [&](const Bvh8Node& node, float far, float dist[8]) {
            return hull_node_with(node, H, P.near_off, far, dist, [](__m256 a, __m256 b) {
                return static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(a, b, _CMP_LE_OQ)));
            });
        },
        [&](std::uint32_t ref, float) {
            packet8_leaf(bvh, ref, P, 0xFF, bt, out_u, out_v, out_prim, best);
            return lane_max8(best);
        });
    finish_best8(bt, out_prim, out_t);
}

/// Direction octant, dominant axis and the sign of t_min: rays with different keys cannot share
/// a packet or group (bits 0-2: the octant).
inline int coherence_key(const Ray& r) {
    const float ax = abs_f(r.dir.x), ay = abs_f(r.dir.y), az = abs_f(r.dir.z);
    const int kz = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
    return (__builtin_signbit(r.dir.x) ? 1 : 0) | (__builtin_signbit(r.dir.y) ? 2 : 0) |
           (__builtin_signbit(r.dir.z) ? 4 : 0) | (kz << 3) | (r.t_min >= 0 ? 0 : 64);
}

// ---- ray streams -----------------------------------------------------------------------------
// Incoherent rays of a batch, sorted by direction octant into streams of up to 32, walk the tree
// together (Embree's stream tracing): a node is fetched once for every ray of the stream that
// reaches it, its eight boxes are loaded once, and each of those rays tests them with the
// single-ray box test against its own best hit so far; the rays entering each child are gathered
// with vector ORs (stream_node; 1.16-1.18x an earlier form that called the single-ray node test
// per ray and scattered its hit bits in a scalar loop). Leaves test each ray with the single-ray
// packet test.
//  * Any-hit: the children go on in the single-ray walk's order (the last entered slot first,
//    then down); a ray leaves the stream at its first hit, so it stops at the single-ray path's
//    hit, the same triangle and t. (Against the first slot first, as before: the benchmark's
//    shadow batches 0.85-1.27x, 0.82-1.18x with the light moved to the other side; which
//    order meets a blocker sooner depends on the scene and the light, not on the path.)
//  * Closest hit: the children go on nearest first by the smallest entry distance of their
//    rays; every ray keeps its own best hit (ties to the lower id), so its closest hit is the
//    single-ray one bit for bit (the minimum over a superset of the same genuine hits). An
//    Ops may provide order_far_to_near(dist, mask, order[8]) (the child indices far to near),
//    used where 3 or more children are entered; otherwise an insertion sort orders them.
// Rays with t_min < 0 or invalid ones take the single-ray path.

constexpr int kStreamSize = 32;

struct StreamEntry {
    std::uint32_t ref;
    std::uint32_t rays;
    float dist; ///< closest hits: the smallest entry distance of its rays
};

/// The stream's rays, axis by axis, for the box test of one node against each of them; t_max
/// shrinks to a ray's best hit as the walk goes.
struct StreamRays {
    alignas(32) float org[3][kStreamSize], inv_near[3][kStreamSize], inv_far[3][kStreamSize];
    alignas(32) float t_min[kStreamSize], t_max[kStreamSize];
    // the packet test's: origin and shear along kx, ky, kz, and the permutation as lane bases
    // in a corner's 12 floats (4 kx, 4 ky, 4 kz): lane indices for a leaf test of several rays
    // in vector lanes (Ops::stream_leaf), four times RayPre::off for one ray's packet test
    alignas(32) float ok[3][kStreamSize], shear[3][kStreamSize];
    alignas(32) std::int32_t axis4[3][kStreamSize];
};

/// Sets up rays[ids[j..j+8)] (the last id repeated past n) lane by lane with setup_ray's
/// arithmetic (IEEE divisions and products, the same choices), into lanes j..j+8 of `s`;
/// returns the valid ones (bit l: ray j + l). Every ray has t_min >= 0. (Against setting up
/// each ray with setup_ray_sse, scattering it into `s` and rebuilding the packet test's
/// constants from its RayPre at every leaf: diffuse batches +3..23%, shadow +1..4%.)
inline unsigned setup_stream8(const Ray* rays, const std::uint32_t* ids, int j, int n,
                              StreamRays& s) {
    const Ray* p[8];
    for (int l = 0; l < 8; ++l)
        p[l] = rays + ids[j + l < n ? j + l : n - 1];
    __m256 f[8];
    load_rays8(p, f);
    const __m256 ox = f[0], oy = f[1], oz = f[2], dx = f[4], dy = f[5], dz = f[6];
    const __m256 zero = _mm256_setzero_ps();
    auto bits = [](__m256 m) { return static_cast<unsigned>(_mm256_movemask_ps(m)); };
    const unsigned valid = valid_rays8(f);
    _mm256_store_ps(&s.org[0][j], ox);
    _mm256_store_ps(&s.org[1][j], oy);
    _mm256_store_ps(&s.org[2][j], oz);
    _mm256_store_ps(&s.t_min[j], f[3]);
    _mm256_store_ps(&s.t_max[j], f[7]);
    const __m256 sign = _mm256_set1_ps(-0.0f), one = _mm256_set1_ps(1.0f);
    const __m256 down = _mm256_set1_ps(kSlackDown), up = _mm256_set1_ps(kSlackUp);
    const __m256 d[3] = {dx, dy, dz};
    __m256 a[3];
    for (int k = 0; k < 3; ++k) {
        a[k] = _mm256_andnot_ps(sign, d[k]);
        const __m256 inv = inverse8(d[k]);
        _mm256_store_ps(&s.inv_near[k][j], _mm256_mul_ps(inv, down));
        _mm256_store_ps(&s.inv_far[k][j], _mm256_mul_ps(inv, up));
    }
    // set_shear lane by lane: kz the dominant axis (ties as there), (kx, ky) its cyclic
    // successors, swapped where d[kz] < 0.
    const __m256 x_gt_y = _mm256_cmp_ps(a[0], a[1], _CMP_GT_OQ);
    const __m256 z0 = _mm256_and_ps(x_gt_y, _mm256_cmp_ps(a[0], a[2], _CMP_GT_OQ));
    const __m256 z1 = _mm256_andnot_ps(x_gt_y, _mm256_cmp_ps(a[1], a[2], _CMP_GT_OQ));
    auto by_kz = [&](__m256 if0, __m256 if1, __m256 if2) {
        return _mm256_blendv_ps(_mm256_blendv_ps(if2, if1, z1), if0, z0);
    };
    const __m256 dkz = by_kz(dx, dy, dz);
    const __m256 neg = _mm256_cmp_ps(dkz, zero, _CMP_LT_OQ);
    const __m256 dkx = by_kz(dy, dz, dx), dky = by_kz(dz, dx, dy); // before the swap
    const __m256 okx = by_kz(oy, oz, ox), oky = by_kz(oz, ox, oy);
    _mm256_store_ps(&s.ok[0][j], _mm256_blendv_ps(okx, oky, neg));
    _mm256_store_ps(&s.ok[1][j], _mm256_blendv_ps(oky, okx, neg));
    _mm256_store_ps(&s.ok[2][j], by_kz(ox, oy, oz));
    _mm256_store_ps(&s.shear[0][j], _mm256_div_ps(_mm256_blendv_ps(dkx, dky, neg), dkz));
    _mm256_store_ps(&s.shear[1][j], _mm256_div_ps(_mm256_blendv_ps(dky, dkx, neg), dkz));
    _mm256_store_ps(&s.shear[2][j], _mm256_div_ps(one, dkz));
    const unsigned m0 = bits(z0), m1 = bits(z1), mn = bits(neg);
    for (int l = 0; l < 8; ++l) {
        const int kz = (m0 >> l & 1) ? 0 : (m1 >> l & 1) ? 1 : 2;
        int kx = kz == 2 ? 0 : kz + 1, ky = kx == 2 ? 0 : kx + 1;
        if (mn >> l & 1) {
            const int k = kx;
            kx = ky;
            ky = k;
        }
        s.axis4[0][j + l] = 4 * kx;
        s.axis4[1][j + l] = 4 * ky;
        s.axis4[2][j + l] = 4 * kz;
    }
    const int lanes = n - j < 8 ? n - j : 8;
    return valid & ((1u << lanes) - 1);
}

/// Node `n`'s eight boxes against every ray in `m` (all of one octant, t_min >= 0) by the
/// single-ray box test, operation for operation: lane c of the result holds the rays that enter
/// child c; with Dist, lane c of `dist` the smallest of their entry distances.
template <bool Dist>
inline __m256i stream_node(const Bvh8Node& n, const StreamRays& s, const int near_off[3],
                           std::uint32_t m, __m256* dist) {
    const float* b = n.bounds;
    const __m256 bnx = _mm256_load_ps(b + near_off[0]), bfx = _mm256_load_ps(b + 8 - near_off[0]);
    const __m256 bny = _mm256_load_ps(b + 16 + near_off[1]),
                 bfy = _mm256_load_ps(b + 24 - near_off[1]);
    const __m256 bnz = _mm256_load_ps(b + 32 + near_off[2]),
                 bfz = _mm256_load_ps(b + 40 - near_off[2]);
    const __m256 inf = _mm256_set1_ps(__builtin_inff());
    __m256i acc = _mm256_setzero_si256();
    __m256 near = inf;
    do {
        const int i = __builtin_ctz(m);
        m &= m - 1;
        const __m256 ox = _mm256_broadcast_ss(&s.org[0][i]), oy = _mm256_broadcast_ss(&s.org[1][i]),
                     oz = _mm256_broadcast_ss(&s.org[2][i]);
        const __m256 tnx =
            _mm256_mul_ps(_mm256_sub_ps(bnx, ox), _mm256_broadcast_ss(&s.inv_near[0][i]));
        const __m256 tfx =
            _mm256_mul_ps(_mm256_sub_ps(bfx, ox), _mm256_broadcast_ss(&s.inv_far[0][i]));
        const __m256 tny =
            _mm256_mul_ps(_mm256_sub_ps(bny, oy), _mm256_broadcast_ss(&s.inv_near[1][i]));
        const __m256 tfy =
            _mm256_mul_ps(_mm256_sub_ps(bfy, oy), _mm256_broadcast_ss(&s.inv_far[1][i]));
        const __m256 tnz =
            _mm256_mul_ps(_mm256_sub_ps(bnz, oz), _mm256_broadcast_ss(&s.inv_near[2][i]));
        const __m256 tfz =
            _mm256_mul_ps(_mm256_sub_ps(bfz, oz), _mm256_broadcast_ss(&s.inv_far[2][i]));
        const __m256 t_near = _mm256_max_ps(_mm256_max_ps(_mm256_max_ps(tnx, tny), tnz),
                                            _mm256_broadcast_ss(&s.t_min[i]));
        const __m256 t_far = _mm256_min_ps(_mm256_min_ps(_mm256_min_ps(tfx, tfy), tfz),
                                           _mm256_broadcast_ss(&s.t_max[i]));
        const __m256 hit = _mm256_cmp_ps(t_near, t_far, _CMP_LE_OQ);
        acc = _mm256_or_si256(acc, _mm256_and_si256(_mm256_castps_si256(hit),
                                                    _mm256_set1_epi32(static_cast<int>(1u << i))));
        if constexpr (Dist)
            near = _mm256_min_ps(near, _mm256_blendv_ps(inf, t_near, hit));
    } while (m);
    if constexpr (Dist)
        *dist = near;
    return acc;
}

/// The stream of rays[ids[0..n)] (one octant, n <= kStreamSize).
template <class Ops, bool AnyHit>
void trace_stream(const BvhView& bvh, const Ray* rays, Hit* hits, const std::uint32_t* ids, int n) {
    StreamRays s;
    float best_u[kStreamSize], best_v[kStreamSize];
    std::uint32_t best_prim[kStreamSize];
    std::uint32_t live = 0, done = 0; // done: any-hit rays that have their hit
    for (int i = 0; i < n; ++i) {
        best_u[i] = best_v[i] = 0;
        best_prim[i] = kInvalidPrim;
    }
    for (int j = 0; j < n; j += 8)
        live |= setup_stream8(rays, ids, j, n, s) << j;
    if (live) {
        // One octant: the near planes are the same for every ray (as setup_ray's near_off).
        const Ray& lead = rays[ids[__builtin_ctz(live)]];
        const int near_off[3] = {__builtin_signbit(lead.dir.x) ? 8 : 0,
                                 __builtin_signbit(lead.dir.y) ? 8 : 0,
                                 __builtin_signbit(lead.dir.z) ? 8 : 0};
        StreamEntry stack[kStackSize];
        int sp = 0;
        stack[sp++] = {bvh.root, live, 0.0f};
        while (sp > 0) {
            --sp;
            std::uint32_t ref = stack[sp].ref;
            std::uint32_t m = stack[sp].rays & ~done;
            if (!m)
                continue;
            // Descend without the stack while some child is entered.
            while (!(ref & kLeafBit)) {
                const Bvh8Node& node = node_at(bvh, ref);
                alignas(32) std::uint32_t child_rays[8];
                alignas(32) float child_dist[8];
                __m256 dist;
                const __m256i acc = stream_node<!AnyHit>(node, s, near_off, m, &dist);
                _mm256_store_si256(reinterpret_cast<__m256i*>(child_rays), acc);
                unsigned any =
                    0xFFu & ~static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(
                                _mm256_cmpeq_epi32(acc, _mm256_setzero_si256()))));
                if (!any) {
                    ref = kEmptyRef;
                    break;
                }
                if constexpr (AnyHit) {
                    const int c = 31 - __builtin_clz(any);
                    any &= ~(1u << c);
                    while (any) { // the others wait on the stack, the next highest on top
                        const int d = __builtin_ctz(any);
                        any &= any - 1;
                        stack[sp++] = {node.child[d].bits, child_rays[d], 0.0f};
                        prefetch_ref(bvh, node.child[d].bits);
                    }
                    ref = node.child[c].bits;
                    m = child_rays[c];
                } else { // far to near on the stack, then the nearest goes on
                    _mm256_store_ps(child_dist, dist);
                    const int base = sp;
                    if constexpr (requires(std::uint32_t * o) {
                                      Ops::order_far_to_near(child_dist, any, o);
                                  }) {
                        if (const int entered = __builtin_popcount(any); entered >= 3) {
                            alignas(32) std::uint32_t order[8];
                            Ops::order_far_to_near(child_dist, any, order);
                            for (int j = 0; j < entered; ++j) {
                                const std::uint32_t c = order[j];
                                stack[sp++] = {node.child[c].bits, child_rays[c], child_dist[c]};
                            }
                            any = 0;
                        }
                    }
                    while (any) { // insertion sort
                        const int c = __builtin_ctz(any);
                        any &= any - 1;
                        const StreamEntry e{node.child[c].bits, child_rays[c], child_dist[c]};
                        int j = sp++;
                        while (j > base && stack[j - 1].dist < e.dist) {
                            stack[j] = stack[j - 1];
                            --j;
                        }
                        stack[j] = e;
                    }
                    --sp;
                    ref = stack[sp].ref;
                    m = stack[sp].rays;
                    for (int k = sp - 1; k >= base; --k)
                        prefetch_ref(bvh, stack[k].ref);
                }
            }
            if (ref == kEmptyRef)
                continue;
            const std::uint32_t first = ref & ((1u << 27) - 1);
            const std::uint32_t count = ((ref >> 27) & 0xFu) + 1;
            if constexpr (requires(std::uint32_t * p, float* f) {
                              Ops::template stream_leaf<AnyHit>(bvh.packets, count, s, m, f, f, p,
                                                                done);
                          }) {
                if (m & (m - 1)) { // two or more rays: in vector lanes together
                    Ops::template stream_leaf<AnyHit>(bvh.packets + first, count, s, m, best_u,
                                                      best_v, best_prim, done);
                    m = 0;
                }
            }
            while (m) {
                const int i = __builtin_ctz(m);
                m &= m - 1;
                typename Ops::PacketRegs g;
                g.okx = _mm_set1_ps(s.ok[0][i]);
                g.oky = _mm_set1_ps(s.ok[1][i]);
                g.okz = _mm_set1_ps(s.ok[2][i]);
                g.sx = _mm_set1_ps(s.shear[0][i]);
                g.sy = _mm_set1_ps(s.shear[1][i]);
                g.sz = _mm_set1_ps(s.shear[2][i]);
                g.tmin4 = _mm_set1_ps(s.t_min[i]);
                // RayPre::off: the lane base 4k in floats is set_shear's byte offset 16k.
                constexpr std::ptrdiff_t kFloat = sizeof(float);
                const std::ptrdiff_t off[3] = {s.axis4[0][i] * kFloat, s.axis4[1][i] * kFloat,
                                               s.axis4[2][i] * kFloat};
                for (std::uint32_t k = 0; k < count; ++k) {
                    const TriPacket4& pk = bvh.packets[first + k];
                    float t[4], u[4], v[4];
                    unsigned hit = Ops::packet(pk, g, off, s.t_max[i], t, u, v);
                    if constexpr (AnyHit) {
                        if (hit) {
                            const int l = __builtin_ctz(hit);
                            s.t_max[i] = t[l];
                            best_u[i] = u[l];
                            best_v[i] = v[l];
                            best_prim[i] = pk.prim[l];
                            done |= 1u << i;
                            break;
                        }
                    } else {
                        while (hit) {
                            const int l = __builtin_ctz(hit);
                            hit &= hit - 1;
                            const std::uint32_t prim = pk.prim[l];
                            if (t[l] < s.t_max[i] || (t[l] == s.t_max[i] && prim < best_prim[i])) {
                                s.t_max[i] = t[l];
                                best_u[i] = u[l];
                                best_v[i] = v[l];
                                best_prim[i] = prim;
                            }
                        }
                    }
                }
            }
            if (AnyHit && done == live)
                break;
        }
    }
    for (int i = 0; i < n; ++i) {
        const bool found = best_prim[i] != kInvalidPrim;
        const float tuv[3] = {found ? s.t_max[i] : __builtin_inff(), best_u[i], best_v[i]};
        store_hit(&hits[ids[i]], tuv, best_prim[i]);
    }
}

/// Queries for rays[ids[0..n)]: streams by octant for rays with t_min >= 0, the rest one by one.
template <class Ops>
void trace_streams(const BvhView& bvh, const Ray* rays, Hit* hits, const std::uint32_t* ids,
                   std::size_t n, Query q) {
    std::uint32_t bucket[8][kStreamSize];
    int fill[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    auto flush = [&](int o) {
        if (q == Query::AnyHit)
            trace_stream<Ops, true>(bvh, rays, hits, bucket[o], fill[o]);
        else
            trace_stream<Ops, false>(bvh, rays, hits, bucket[o], fill[o]);
        fill[o] = 0;
    };
    for (std::size_t j = 0; j < n; ++j) {
        const std::uint32_t i = ids[j];
        const Ray& r = rays[i];
        if (!(r.t_min >= 0)) {
            trace_range<Ops>(bvh, rays + i, hits + i, 1, q);
            continue;
        }
        const int o = coherence_key(r) & 7; // the octant
        bucket[o][fill[o]++] = i;
        if (fill[o] == kStreamSize)
            flush(o);
    }
    for (int o = 0; o < 8; ++o)
        if (fill[o])
            flush(o);
}

/// Picks, for one thread, how its incoherent closest-hit rays are traced (IncoherentRays::Auto),
/// by timing both ways on the thread's own chunks of such rays (those of at least kMinRays).
///  * A probe takes four chunks: streams, walks, walks, streams, each timed by the time-stamp
///    counter. That order cancels, to first order, the drift of the rays' cost from chunk to
///    chunk (neighbouring chunks hold neighbouring pixels' rays) and the gain of a chunk from
///    its predecessor's nodes still in cache.
///  * Its verdict is walks when they cost at least 5% fewer cycles per ray. The choice changes
///    when two probes in a row say so: one slow chunk (an interrupt, a page fault) does not
///    switch it.
///  * After a verdict that agrees with the choice the next probe comes four times as late (up
///    to kMaxPeriod chunks), after one that does not it comes soon (kMinPeriod): the loser
///    costs 2 chunks in 1024 once settled, and a new choice is confirmed quickly.
///  * The first probe waits kWarmUp chunks, so that the tree's first touches do not count.
/// Both ways give the same hits, so the choice (which depends on timing) changes only the speed.
/// Measured on the benchmark's diffuse bounces: streams win on the scenes of up to 1.3M
/// triangles (1.1-2x on the soup, the engine and the bunny, whose trees are tested more than
/// fetched), walks on the 2M-triangle terrain (1.35x) and the sphereflake (1.02-1.05x), whose
/// rays wait on memory.
struct IncoherentChooser {
    static constexpr unsigned kWarmUp = 8, kProbe = 4, kMinPeriod = 16, kMaxPeriod = 1024;
    static constexpr std::size_t kMinRays = 64;
    const void* tree = nullptr; ///< the nodes of the tree these figures are for
    unsigned chunk = 0;         ///< chunks since the last probe began
    unsigned next = kWarmUp;    ///< `chunk` at which the next probe begins
    unsigned period = kMinPeriod;
    unsigned long long cycles[2] = {0, 0}, rays[2] = {0, 0}; ///< streams, walks in the probe
    bool walks = false;                                      ///< the choice
    bool verdict = false;                                    ///< of the last probe
};
thread_local IncoherentChooser incoherent_chooser;

/// Queries for rays[ids[0..n)] (incoherent rays of one chunk): any hits by octant streams,
/// closest hits by octant streams or interleaved walks, as bvh.incoherent asks (Auto: chosen by
/// IncoherentChooser).
template <class StreamOps, class WalkOps>
void trace_incoherent(const BvhView& bvh, const Ray* rays, Hit* hits, const std::uint32_t* ids,
                      std::size_t n, Query q) {
    auto trace = [&](bool walks) {
        if (walks)
            trace_walks<WalkOps>(bvh, rays, hits, ids, n);
        else
            trace_streams<StreamOps>(bvh, rays, hits, ids, n, Query::Closest);
    };
    if (q == Query::AnyHit) { // (walks measured 0.6-0.9x the streams on shadow rays)
        trace_streams<StreamOps>(bvh, rays, hits, ids, n, q);
        return;
    }
    if (bvh.incoherent != IncoherentRays::Auto) {
        trace(bvh.incoherent == IncoherentRays::Walks);
        return;
    }
    IncoherentChooser& c = incoherent_chooser;
    if (c.tree != bvh.nodes)
        c = IncoherentChooser{bvh.nodes};
    if (n < IncoherentChooser::kMinRays || c.chunk < c.next) {
        c.chunk += n >= IncoherentChooser::kMinRays;
        trace(c.walks);
        return;
    }
    const unsigned k = c.chunk++ - c.next; // the probe's k-th chunk
    const int way = k == 1 || k == 2;      // streams, walks, walks, streams
    const unsigned long long t0 = __builtin_ia32_rdtsc();
    trace(way == 1);
    c.cycles[way] += __builtin_ia32_rdtsc() - t0;
    c.rays[way] += n;
    if (k + 1 < IncoherentChooser::kProbe)
        return;
    // Cycles per ray, compared by cross-multiplying.
    const double streams = static_cast<double>(c.cycles[0]) * static_cast<double>(c.rays[1]),
                 walks = static_cast<double>(c.cycles[1]) * static_cast<double>(c.rays[0]);
    const bool verdict = walks < 0.95 * streams;
    if (verdict == c.verdict)
        c.walks = verdict;
    c.verdict = verdict;
    c.period = verdict != c.walks                             ? IncoherentChooser::kMinPeriod
               : c.period < IncoherentChooser::kMaxPeriod / 4 ? 4 * c.period
                                                              : IncoherentChooser::kMaxPeriod;
    c.chunk = 0;
    c.next = c.period;
    c.cycles[0] = c.cycles[1] = c.rays[0] = c.rays[1] = 0;
}

/// Eight rays' closest hits as one packet when the rays are coherent; false, with nothing
/// traced, otherwise.
template <class Ops>
bool trace_packet8_if_coherent(const BvhView& bvh, const Ray* rays, Hit* hits) {
    // Cheap screen first (direction signs, dominant axis and t_min's sign of the first and last
    // rays), so that incoherent batches pay almost nothing for the packet path.
    const int k0 = coherence_key(rays[0]);
    if (k0 >= 64 || coherence_key(rays[7]) != k0)
        return false;
    Packet8 P;
    if (!make_packet8(rays, P))
        return false;
    alignas(32) float t_max[8];
    float t[8], u[8], v[8];
    std::uint32_t prim[8];
    _mm256_store_ps(t_max, P.tmax);
    if (beam8(P, bvh) <= 1.0f)
        trace_hull8(bvh, P, make_hull8(P), t_max, t, u, v, prim);
    else
        trace_packet8(bvh, P, t_max, t, u, v, prim);
    for (int l = 0; l < 8; ++l) {
        const float tuv[3] = {t[l], u[l], v[l]};
        store_hit(&hits[l], tuv, prim[l]);
    }
    return true;
}

/// True when the two rays' directions are within about 6 degrees of each other. A group of rays
/// whose rays differ in octant or permutation but not in direction (camera rays where an axis
/// of the image crosses zero) traces its closest hits faster ray by ray than in streams (6% on
/// the bunny's primary rays), which pay off for directions that really differ (diffuse
/// bounces: 1.1-1.5x).
inline bool similar_directions(const Ray& a, const Ray& b) {
    const float d = a.dir.x * b.dir.x + a.dir.y * b.dir.y + a.dir.z * b.dir.z;
    const float aa = a.dir.x * a.dir.x + a.dir.y * a.dir.y + a.dir.z * a.dir.z;
    const float bb = b.dir.x * b.dir.x + b.dir.y * b.dir.y + b.dir.z * b.dir.z;
    return d > 0 && d * d >= 0.99f * aa * bb;
}

/// A batch: closest hits of groups of 8 consecutive coherent rays go through trace_packet8, of
/// other groups with similar directions through single-ray walks; the other rays are gathered,
/// a thousand at a time, into octant streams or interleaved walks (trace_incoherent) for their
/// closest hits, into octant streams for any hit. (Any-hit rays all take
/// streams: 1.1-1.6x the 8-ray packets on the benchmark's shadow rays, all but its smallest
/// scene, where they are 10-15% slower; a beam limit like the AVX-512 path's did not find that
/// case without losing elsewhere.)
template <class Ops>
void trace_range_packets(const BvhView& bvh, const Ray* rays, Hit* hits, std::size_t count,
                         Query q) {
    if (bvh.root == kEmptyRef) {
        trace_range<Ops>(bvh, rays, hits, count, q);
        return;
    }
    constexpr std::size_t kChunk = 1024;
    std::uint32_t rest[kChunk];
    for (std::size_t c = 0; c < count; c += kChunk) {
        const std::size_t end = c + kChunk < count ? c + kChunk : count;
        std::size_t n_rest = 0, i = c;
        if (q == Query::Closest)
            for (; i + 8 <= end; i += 8) {
                if (trace_packet8_if_coherent<Ops>(bvh, rays + i, hits + i))
                    continue;
                if (similar_directions(rays[i], rays[i + 7]))
                    trace_range<Ops>(bvh, rays + i, hits + i, 8, q);
                else
                    for (std::uint32_t l = 0; l < 8; ++l)
                        rest[n_rest++] = static_cast<std::uint32_t>(i - c) + l;
            }
        for (; i < end; ++i)
            rest[n_rest++] = static_cast<std::uint32_t>(i - c);
        trace_incoherent<Ops, Ops>(bvh, rays + c, hits + c, rest, n_rest, q);
    }
}

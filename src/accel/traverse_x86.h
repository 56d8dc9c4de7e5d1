// SPDX-License-Identifier: MIT
// Private: per-ray registers and the 4-wide watertight packet test, shared by the AVX2 and
// AVX-512 traversal files. Included inside their anonymous namespace, after traverse_impl.h.

struct X86PacketOps {
    struct RayRegs {
        __m256 ox, oy, oz, nx, ny, nz, fx, fy, fz, tmin8; // n, f: inverse directions for entries, exits
        __m128 okx, oky, okz, sx, sy, sz, tmin4;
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
        const float* base = &n.lo_x[0];
        const __m256 inx = g.nx, iny = g.ny, inz = g.nz, ifx = g.fx, ify = g.fy, ifz = g.fz;
        const __m256 tnx = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + r.near_off[0]), g.ox), inx);
        const __m256 tfx = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 8 - r.near_off[0]), g.ox), ifx);
        const __m256 tny = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 16 + r.near_off[1]), g.oy), iny);
        const __m256 tfy = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 24 - r.near_off[1]), g.oy), ify);
        const __m256 tnz = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 32 + r.near_off[2]), g.oz), inz);
        const __m256 tfz = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 40 - r.near_off[2]), g.oz), ifz);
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

    /// The watertight test on 4 lanes, operation for operation as in the scalar path.
    static unsigned packet(const TriPacket4& p, const RayRegs& g, const RayPre& r, float t_max,
                           float t[4], float u[4], float v[4]) {
        const __m128 a_kx = _mm_sub_ps(_mm_load_ps(p.p[0][r.kx]), g.okx);
        const __m128 a_ky = _mm_sub_ps(_mm_load_ps(p.p[0][r.ky]), g.oky);
        const __m128 a_kz = _mm_sub_ps(_mm_load_ps(p.p[0][r.kz]), g.okz);
        const __m128 b_kx = _mm_sub_ps(_mm_load_ps(p.p[1][r.kx]), g.okx);
        const __m128 b_ky = _mm_sub_ps(_mm_load_ps(p.p[1][r.ky]), g.oky);
        const __m128 b_kz = _mm_sub_ps(_mm_load_ps(p.p[1][r.kz]), g.okz);
        const __m128 c_kx = _mm_sub_ps(_mm_load_ps(p.p[2][r.kx]), g.okx);
        const __m128 c_ky = _mm_sub_ps(_mm_load_ps(p.p[2][r.ky]), g.oky);
        const __m128 c_kz = _mm_sub_ps(_mm_load_ps(p.p[2][r.kz]), g.okz);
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
        if (const int zm = _mm_movemask_ps(any_zero)) {
            // Rare: an edge function is exactly 0 in float. Redo those lanes in double.
            alignas(16) float axs[4], ays[4], bxs[4], bys[4], cxs[4], cys[4], us[4], vs[4], ws[4];
            _mm_store_ps(axs, ax); _mm_store_ps(ays, ay); _mm_store_ps(bxs, bx);
            _mm_store_ps(bys, by); _mm_store_ps(cxs, cx); _mm_store_ps(cys, cy);
            _mm_store_ps(us, U); _mm_store_ps(vs, V); _mm_store_ps(ws, W);
            for (int l = 0; l < 4; ++l)
                if (zm & (1 << l))
                    edge_functions_double(axs[l], ays[l], bxs[l], bys[l], cxs[l], cys[l], us[l], vs[l], ws[l]);
            U = _mm_load_ps(us);
            V = _mm_load_ps(vs);
            W = _mm_load_ps(ws);
        }
        const __m128 neg = _mm_or_ps(_mm_or_ps(_mm_cmplt_ps(U, zero), _mm_cmplt_ps(V, zero)), _mm_cmplt_ps(W, zero));
        const __m128 pos = _mm_or_ps(_mm_or_ps(_mm_cmpgt_ps(U, zero), _mm_cmpgt_ps(V, zero)), _mm_cmpgt_ps(W, zero));
        // Most packets fail here: skip the division when no lane is inside all three edges.
        if (_mm_movemask_ps(_mm_and_ps(neg, pos)) == 0xF)
            return 0;
        const __m128 det = _mm_add_ps(_mm_add_ps(U, V), W);
        const __m128 T = _mm_add_ps(_mm_add_ps(_mm_mul_ps(U, _mm_mul_ps(g.sz, a_kz)),
                                               _mm_mul_ps(V, _mm_mul_ps(g.sz, b_kz))),
                                    _mm_mul_ps(W, _mm_mul_ps(g.sz, c_kz)));
        const __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), det);
        const __m128 tt = _mm_mul_ps(T, inv);
        __m128 ok = _mm_andnot_ps(_mm_and_ps(neg, pos), _mm_cmpneq_ps(det, zero));
        ok = _mm_and_ps(ok, _mm_and_ps(_mm_cmpge_ps(tt, g.tmin4), _mm_cmple_ps(tt, _mm_set1_ps(t_max))));
        const unsigned mask = static_cast<unsigned>(_mm_movemask_ps(ok));
        if (mask) {
            _mm_storeu_ps(t, tt);
            _mm_storeu_ps(u, _mm_mul_ps(V, inv));
            _mm_storeu_ps(v, _mm_mul_ps(W, inv));
        }
        return mask;
    }
};

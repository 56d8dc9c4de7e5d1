// SPDX-License-Identifier: MIT
// The `tritrace._tritrace` extension: numpy arrays in, numpy arrays out, the GIL released while
// the library works. The Python-facing classes and docs live in python/tritrace/__init__.py.
#include <tritrace/core/memory.h>
#include <tritrace/core/parallel.h>
#include <tritrace/geometry/kernel_watertight.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/io/scene_io.h>
#include <tritrace/render/render_options.h>
#include <tritrace/scene/scene.h>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>

namespace py = pybind11;
using namespace tritrace;

namespace {

constexpr std::size_t kChunk = 1024; // rays converted and traced together (48 KB on the stack)

[[noreturn]] void value_error(const std::string& msg) {
    throw py::value_error(msg);
}
[[noreturn]] void type_error(const std::string& msg) {
    throw py::type_error(msg);
}

/// A read-only (K, 3) or broadcast (3,) array of float32 or float64, read in place with its
/// own strides: no copy for the dtypes the library can read directly.
class Vec3Array {
public:
    Vec3Array(const py::handle& obj, const char* name) {
        py::array arr = py::array::ensure(obj);
        if (!arr)
            type_error(std::string(name) + " must be an array of shape (N, 3)");
        const char kind = arr.dtype().kind();
        if (kind != 'f' && kind != 'i' && kind != 'u')
            type_error(std::string(name) + " must hold real numbers, not dtype " +
                       std::string(py::str(arr.dtype())));
        if (kind != 'f' || (arr.itemsize() != 4 && arr.itemsize() != 8))
            arr = py::array_t<double, py::array::forcecast>::ensure(arr); // ints, float16, ...
        if (arr.ndim() == 1 && arr.shape(0) == 3) {
            broadcast_ = true;
            count_ = 1;
        } else if (arr.ndim() == 2 && arr.shape(1) == 3) {
            count_ = std::size_t(arr.shape(0));
        } else {
            std::string shape = "(";
            for (py::ssize_t d = 0; d < arr.ndim(); ++d)
                shape += (d ? ", " : "") + std::to_string(arr.shape(d));
            value_error(std::string(name) + " must have shape (N, 3) or (3,), not " + shape +
                        (arr.ndim() == 1 ? ",)" : ")"));
        }
        f64_ = arr.itemsize() == 8;
        data_ = static_cast<const char*>(arr.data());
        s0_ = broadcast_ ? 0 : arr.strides(0);
        s1_ = arr.strides(arr.ndim() - 1);
        keep_ = std::move(arr);
    }
    std::size_t count() const noexcept { return count_; }
    bool broadcast() const noexcept { return broadcast_; }
    /// float32 with rows of 3 packed floats (C order), or a broadcast (3,) float32.
    bool packed_float() const noexcept { return !f64_ && s1_ == 4 && (broadcast_ || s0_ == 12); }
    const float* row0() const noexcept { return reinterpret_cast<const float*>(data_); }
    bool is_double() const noexcept { return f64_; }
    /// Row i (row 0 for every i when broadcast), as T.
    template <typename T>
    Vec3T<T> at(std::size_t i) const noexcept {
        return f64_ ? at_as<T, double>(i) : at_as<T, float>(i);
    }
    /// Row i, knowing the stored type is Src (hot loops dispatch once, outside).
    template <typename T, typename Src>
    Vec3T<T> at_as(std::size_t i) const noexcept {
        const char* p = data_ + py::ssize_t(i) * s0_;
        return {T(*reinterpret_cast<const Src*>(p)), T(*reinterpret_cast<const Src*>(p + s1_)),
                T(*reinterpret_cast<const Src*>(p + 2 * s1_))};
    }

private:
    py::array keep_;
    const char* data_ = nullptr;
    py::ssize_t s0_ = 0, s1_ = 0;
    std::size_t count_ = 0;
    bool broadcast_ = false, f64_ = false;
};

/// t_min / t_max: a number, or one per ray.
class ScalarArray {
public:
    ScalarArray(const py::handle& obj, const char* name, std::size_t rays) {
        auto arr = py::array_t<double, py::array::forcecast>::ensure(obj);
        if (!arr)
            type_error(std::string(name) + " must be a number or an array of shape (N,)");
        if (arr.ndim() == 0 || (arr.ndim() == 1 && arr.shape(0) == 1)) {
            value_ = *arr.data();
        } else if (arr.ndim() == 1 && std::size_t(arr.shape(0)) == rays) {
            per_ray_ = arr;
            has_per_ray_ = true;
        } else {
            value_error(std::string(name) + " must be a number or have shape (" +
                        std::to_string(rays) + ",)");
        }
    }
    float at(std::size_t i) const noexcept {
        return float(has_per_ray_ ? per_ray_.data()[i] : value_);
    }
    bool per_ray() const noexcept { return has_per_ray_; }

private:
    py::array_t<double> per_ray_;
    bool has_per_ray_ = false;
    double value_ = 0;
};

/// The rays of one call: origins and directions (either may be broadcast) and the t range.
struct RayBatch {
    Vec3Array org, dir;
    std::size_t count;
    ScalarArray t_min, t_max;

    RayBatch(const py::handle& o, const py::handle& d, const py::handle& tmin,
             const py::handle& tmax)
        : org(o, "origins")
        , dir(d, "directions")
        , count(ray_count(org, dir))
        , t_min(tmin, "t_min", count)
        , t_max(tmax, "t_max", count) {}

    static std::size_t ray_count(const Vec3Array& o, const Vec3Array& d) {
        if (o.broadcast() && d.broadcast())
            return 1;
        if (o.broadcast())
            return d.count();
        if (d.broadcast() || o.count() == d.count())
            return o.count();
        value_error("origins and directions differ in length: " + std::to_string(o.count()) +
                    " and " + std::to_string(d.count()));
    }
    Ray ray(std::size_t i) const noexcept {
        return {org.at<float>(i), t_min.at(i), dir.at<float>(i), t_max.at(i)};
    }
    Rayd ray_double(std::size_t i) const noexcept {
        return {org.at<double>(i), double(t_min.at(i)), dir.at<double>(i), double(t_max.at(i))};
    }
    /// out[k] = ray(first + k) for k < n: the conversion loop, specialised on the stored types.
    void fill(Ray* out, std::size_t first, std::size_t n) const noexcept {
        if (t_min.per_ray() || t_max.per_ray()) {
            for (std::size_t k = 0; k < n; ++k)
                out[k] = ray(first + k);
            return;
        }
        const float lo = t_min.at(0), hi = t_max.at(0);
        auto loop = [&]<typename O, typename D>(O*, D*) {
            for (std::size_t k = 0; k < n; ++k)
                out[k] = {org.at_as<float, O>(first + k), lo, dir.at_as<float, D>(first + k), hi};
        };
        float* f = nullptr;
        double* d = nullptr;
        if (org.packed_float() && dir.packed_float()) { // (K, 3) float32 C order, or (3,)
            const float* o = org.row0();
            const float* v = dir.row0();
            const std::size_t os = org.broadcast() ? 0 : 3, vs = dir.broadcast() ? 0 : 3;
            for (std::size_t k = 0, i = first; k < n; ++k, ++i)
                out[k] = {{o[os * i], o[os * i + 1], o[os * i + 2]},
                          lo,
                          {v[vs * i], v[vs * i + 1], v[vs * i + 2]},
                          hi};
        } else if (org.is_double())
            dir.is_double() ? loop(d, d) : loop(d, f);
        else
            dir.is_double() ? loop(f, d) : loop(f, f);
    }
};

/// Uninitialised 1-D numpy arrays of T carved from one block of huge pages: result arrays of
/// millions of entries then fault in 2 MB at a time (numpy's allocator faults 4 KB pages). The
/// block lives as long as any of the arrays (each holds the capsule that frees it).
class ResultBlock {
public:
    explicit ResultBlock(std::size_t bytes)
        : base_(detail::large_allocate(std::max<std::size_t>(bytes, 64))) {
        capsule_ = py::capsule(base_, [](void* p) { detail::large_deallocate(p); });
    }
    template <typename T>
    py::array take(std::size_t count, std::size_t columns = 1) {
        used_ = (used_ + 63) & ~std::size_t(63);
        T* p = reinterpret_cast<T*>(static_cast<char*>(base_) + used_);
        used_ += count * columns * sizeof(T);
        if (columns == 1)
            return py::array_t<T>({py::ssize_t(count)}, {py::ssize_t(sizeof(T))}, p, capsule_);
        return py::array_t<T>({py::ssize_t(count), py::ssize_t(columns)},
                              {py::ssize_t(columns * sizeof(T)), py::ssize_t(sizeof(T))}, p,
                              capsule_);
    }
    /// Bytes to ask for: `count` entries each of `sizes` bytes, 64-byte aligned apart.
    static std::size_t bytes_for(std::size_t count, std::initializer_list<std::size_t> sizes) {
        std::size_t total = 0;
        for (std::size_t s : sizes)
            total += ((count * s + 63) & ~std::size_t(63));
        return total;
    }

private:
    void* base_;
    py::capsule capsule_;
    std::size_t used_ = 0;
};

/// Runs `fn` without the GIL, on at most `threads` threads (0: all).
template <typename F>
void run_parallel(unsigned threads, F&& fn) {
    py::gil_scoped_release release;
    with_thread_limit(threads, fn);
}

class PyScene {
public:
    PyScene(const py::handle& vertices, const py::handle& faces, const std::string& accel,
            const std::string& kernel, const std::string& bvh_quality) {
        SceneOptions opt = parse_options(accel, kernel, bvh_quality);
        Vec3Array v(vertices, "vertices");
        if (v.broadcast())
            value_error("vertices must have shape (N, 3)");
        TriangleMesh mesh;
        mesh.vertices.resize(v.count());
        if (v.is_double())
            vertices_d_.resize(v.count());
        for (std::size_t i = 0; i < v.count(); ++i) {
            const Vec3d p = v.at<double>(i);
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
                value_error("vertices[" + std::to_string(i) + "] is not finite");
            mesh.vertices[i] = Vec3(p);
            if (v.is_double())
                vertices_d_[i] = p;
        }
        py::array f = py::array::ensure(faces);
        if (!f)
            type_error("faces must be an integer array of shape (M, 3)");
        const char kind = f.dtype().kind();
        if (kind != 'i' && kind != 'u')
            type_error("faces must hold integers, not dtype " + std::string(py::str(f.dtype())));
        if (!(f.ndim() == 2 && f.shape(1) == 3) && !(f.ndim() == 2 && f.shape(0) == 0))
            value_error("faces must have shape (M, 3)");
        auto idx = py::array_t<std::int64_t, py::array::forcecast>::ensure(f);
        const auto r = idx.unchecked<2>();
        const std::size_t m = std::size_t(idx.shape(0));
        if (m >= std::size_t(std::numeric_limits<std::int32_t>::max()))
            value_error("too many faces (at most 2^31 - 2)");
        mesh.triangles.resize(m);
        const auto n = std::int64_t(v.count());
        for (std::size_t i = 0; i < m; ++i)
            for (int k = 0; k < 3; ++k) {
                const std::int64_t id = r(py::ssize_t(i), k);
                if (id < 0 || id >= n)
                    value_error("faces[" + std::to_string(i) + "] refers to vertex " +
                                std::to_string(id) + ", but there are " + std::to_string(n) +
                                " vertices");
                mesh.triangles[i][k] = std::uint32_t(id);
            }
        build(std::move(mesh), opt);
    }

    PyScene(TriangleMesh mesh, const SceneOptions& opt) { build(std::move(mesh), opt); }

    static SceneOptions parse_options(const std::string& accel, const std::string& kernel,
                                      const std::string& bvh_quality) {
        SceneOptions opt;
        const auto q = parse_build_quality(bvh_quality);
        if (!q)
            value_error("bvh_quality must be 'fast', 'medium' or 'high', not '" + bvh_quality +
                        "'");
        opt.bvh_quality = *q;
        const auto a = parse_accel_kind(accel);
        if (!a)
            value_error("accel must be 'bvh' or 'brute', not '" + accel + "'");
        const auto k = parse_kernel_kind(kernel);
        if (!k)
            value_error("kernel must be 'watertight', 'moller' or 'seed', not '" + kernel + "'");
        opt.accel = *a;
        opt.kernel = *k;
        return opt;
    }

    const Scene& scene() const noexcept { return *scene_; }
    bool is_double() const noexcept { return !vertices_d_.empty(); }

    py::array vertices() const {
        py::array_t<float> out({py::ssize_t(scene_->mesh().vertex_count()), py::ssize_t(3)});
        std::memcpy(out.mutable_data(), scene_->mesh().vertices.data(),
                    scene_->mesh().vertex_count() * sizeof(Vec3));
        return out;
    }
    py::array faces() const {
        py::array_t<std::uint32_t> out(
            {py::ssize_t(scene_->mesh().triangle_count()), py::ssize_t(3)});
        std::memcpy(out.mutable_data(), scene_->mesh().triangles.data(),
                    scene_->mesh().triangle_count() * 3 * sizeof(std::uint32_t));
        return out;
    }

    /// Closest (or any) hits: t, u, v, prim, and optionally points and unit geometric normals.
    py::tuple intersect(const py::handle& o, const py::handle& d, const py::handle& tmin,
                        const py::handle& tmax, bool any_hit, bool want_points, bool want_normals,
                        unsigned threads) const {
        const RayBatch rays(o, d, tmin, tmax);
        const bool dbl = is_double();
        const std::size_t fs = dbl ? sizeof(double) : sizeof(float), n = rays.count;
        ResultBlock block(
            ResultBlock::bytes_for(n, {fs, fs, fs, sizeof(std::int32_t), want_points ? 3 * fs : 0,
                                       want_normals ? 3 * sizeof(float) : 0}));
        auto reals = [&](std::size_t columns) {
            return dbl ? block.take<double>(n, columns) : block.take<float>(n, columns);
        };
        py::array t = reals(1), u = reals(1), v = reals(1);
        py::array prim = block.take<std::int32_t>(n);
        py::object points = py::none(), normals = py::none();
        if (want_points)
            points = reals(3);
        if (want_normals)
            normals = block.take<float>(n, 3);
        void* tp = t.mutable_data();
        void* up = u.mutable_data();
        void* vp = v.mutable_data();
        auto* pp = static_cast<std::int32_t*>(prim.mutable_data());
        void* ptp = want_points ? py::array(points).mutable_data() : nullptr;
        float* np = want_normals ? static_cast<float*>(py::array(normals).mutable_data()) : nullptr;
        const Query q = any_hit ? Query::AnyHit : Query::Closest;
        if (!dbl && !ptp && !np) { // the common case, kept free of per-ray branches
            float *ft = static_cast<float*>(tp), *fu = static_cast<float*>(up),
                  *fv = static_cast<float*>(vp);
            run_parallel(threads, [&] {
                parallel_for(rays.count, kChunk, [&](std::size_t b, std::size_t e) {
                    for_each_chunk(rays, b, e, q, [&](std::size_t i, const Hit& h) {
                        ft[i] = h.t;
                        fu[i] = h.u;
                        fv[i] = h.v;
                        pp[i] = std::int32_t(h.prim); // kInvalidPrim becomes -1
                    });
                });
            });
            return py::make_tuple(t, u, v, prim, points, normals);
        }
        run_parallel(threads, [&] {
            parallel_for(rays.count, kChunk, [&](std::size_t b, std::size_t e) {
                for_each_chunk(rays, b, e, q, [&](std::size_t i, const Hit& h) {
                    pp[i] = std::int32_t(h.prim);
                    if (dbl)
                        store_double(rays, i, i, h, static_cast<double*>(tp),
                                     static_cast<double*>(up), static_cast<double*>(vp),
                                     static_cast<double*>(ptp));
                    else
                        store_float(rays, i, i, h, static_cast<float*>(tp), static_cast<float*>(up),
                                    static_cast<float*>(vp), static_cast<float*>(ptp));
                    if (np)
                        store_normal(h, np + 3 * i);
                });
            });
        });
        return py::make_tuple(t, u, v, prim, points, normals);
    }

    py::array occluded(const py::handle& o, const py::handle& d, const py::handle& tmin,
                       const py::handle& tmax, unsigned threads) const {
        const RayBatch rays(o, d, tmin, tmax);
        py::array_t<bool> out(py::ssize_t(rays.count));
        bool* op = out.mutable_data();
        run_parallel(threads, [&] {
            parallel_for(rays.count, kChunk, [&](std::size_t b, std::size_t e) {
                for_each_chunk(rays, b, e, Query::AnyHit,
                               [&](std::size_t i, const Hit& h) { op[i] = h.found(); });
            });
        });
        return out;
    }

    /// All crossings, flattened in ray order: (offsets, t, u, v, prim).
    py::tuple intersect_all(const py::handle& o, const py::handle& d, const py::handle& tmin,
                            const py::handle& tmax, unsigned threads) const {
        const RayBatch rays(o, d, tmin, tmax);
        constexpr std::size_t chunk = 1024;
        const std::size_t chunks = (rays.count + chunk - 1) / chunk;
        std::vector<std::vector<Hit>> found(chunks);
        py::array_t<std::int64_t> offsets(py::ssize_t(rays.count + 1));
        std::int64_t* off = offsets.mutable_data();
        off[0] = 0;
        run_parallel(threads, [&] {
            parallel_for(chunks, 1, [&](std::size_t cb, std::size_t ce) {
                for (std::size_t c = cb; c < ce; ++c) {
                    const std::size_t e = std::min(rays.count, (c + 1) * chunk);
                    for (std::size_t i = c * chunk; i < e; ++i)
                        off[i + 1] = std::int64_t(scene_->intersect_all(rays.ray(i), found[c]));
                }
            });
        });
        for (std::size_t i = 0; i < rays.count; ++i)
            off[i + 1] += off[i];
        const auto total = py::ssize_t(off[rays.count]);
        const bool dbl = is_double();
        py::array t =
            dbl ? py::array(py::array_t<double>(total)) : py::array(py::array_t<float>(total));
        py::array u =
            dbl ? py::array(py::array_t<double>(total)) : py::array(py::array_t<float>(total));
        py::array v =
            dbl ? py::array(py::array_t<double>(total)) : py::array(py::array_t<float>(total));
        py::array_t<std::int32_t> prim(total);
        std::int32_t* pp = prim.mutable_data();
        void* tp = t.mutable_data();
        void* up = u.mutable_data();
        void* vp = v.mutable_data();
        run_parallel(threads, [&] {
            parallel_for(chunks, 1, [&](std::size_t cb, std::size_t ce) {
                for (std::size_t c = cb; c < ce; ++c) {
                    std::size_t at = std::size_t(off[c * chunk]);
                    std::size_t ray = c * chunk;
                    for (std::size_t j = 0; j < found[c].size(); ++j, ++at) {
                        while (std::size_t(off[ray + 1]) <= at)
                            ++ray;
                        const Hit& h = found[c][j];
                        pp[at] = std::int32_t(h.prim);
                        if (dbl)
                            store_double(rays, ray, at, h, static_cast<double*>(tp),
                                         static_cast<double*>(up), static_cast<double*>(vp),
                                         nullptr);
                        else
                            store_float(rays, ray, at, h, static_cast<float*>(tp),
                                        static_cast<float*>(up), static_cast<float*>(vp), nullptr);
                    }
                }
            });
        });
        return py::make_tuple(offsets, t, u, v, prim);
    }

    /// Benchmark aid: milliseconds of each of `repeat` runs of the C++ batch query alone, on
    /// the rays converted to tritrace::Ray beforehand (what the Python path's overhead is
    /// measured against; bench/python_overhead.py).
    std::vector<double> time_batch(const py::handle& o, const py::handle& d, int repeat,
                                   unsigned threads) const {
        const RayBatch rays(o, d, py::float_(0.0), py::float_(INFINITY));
        std::vector<Ray> batch(rays.count);
        for (std::size_t i = 0; i < rays.count; ++i)
            batch[i] = rays.ray(i);
        std::vector<Hit> hits(rays.count);
        std::vector<double> ms;
        run_parallel(threads, [&] {
            for (int r = 0; r < repeat; ++r) {
                const auto t0 = std::chrono::steady_clock::now();
                scene_->intersect(batch, hits);
                ms.push_back(
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                        .count());
            }
        });
        return ms;
    }

    py::array contains(const py::handle& points, unsigned threads) const {
        const Vec3Array p(points, "points");
        py::array_t<bool> out(py::ssize_t(p.count()));
        bool* op = out.mutable_data();
        run_parallel(threads, [&] {
            parallel_for(p.count(), 256, [&](std::size_t b, std::size_t e) {
                for (std::size_t i = b; i < e; ++i)
                    op[i] = scene_->contains(p.at<float>(i));
            });
        });
        return out;
    }

private:
    /// Converts rays [b, e) in chunks that stay in cache, traces each chunk on this thread and
    /// hands every (ray index, hit) to `store`.
    template <typename Store>
    void for_each_chunk(const RayBatch& rays, std::size_t b, std::size_t e, Query q,
                        Store&& store) const {
        Ray batch[kChunk];
        Hit hits[kChunk];
        for (std::size_t c = b; c < e; c += kChunk) {
            const std::size_t n = std::min(kChunk, e - c);
            rays.fill(batch, c, n);
            scene_->intersect_serial(std::span<const Ray>(batch, n), std::span<Hit>(hits, n), q);
            for (std::size_t i = 0; i < n; ++i)
                store(c + i, hits[i]);
        }
    }

    void build(TriangleMesh mesh, const SceneOptions& opt) {
        py::gil_scoped_release release;
        scene_ = std::make_shared<Scene>(std::move(mesh), opt);
    }

    /// Writes hit `h` of ray `ray` to entry `i` of the outputs.
    static void store_float(const RayBatch& rays, std::size_t ray, std::size_t i, const Hit& h,
                            float* t, float* u, float* v, float* points) noexcept {
        t[i] = h.t;
        u[i] = h.u;
        v[i] = h.v;
        if (points) {
            const Ray r = rays.ray(ray);
            const Vec3 p = h.found() ? r.org + r.dir * h.t : Vec3{NAN, NAN, NAN};
            points[3 * i] = p.x, points[3 * i + 1] = p.y, points[3 * i + 2] = p.z;
        }
    }

    /// Double scenes: t, u, v recomputed in double on the triangle the float query found, from
    /// the double vertices and the rays as given (kept as found where the double test, at an
    /// edge, rounds the other way).
    void store_double(const RayBatch& rays, std::size_t ray, std::size_t i, const Hit& h, double* t,
                      double* u, double* v, double* points) const noexcept {
        Hitd out{double(h.t), double(h.u), double(h.v), h.prim};
        const Rayd r = rays.ray_double(ray);
        if (h.found()) {
            const auto& tri = scene_->mesh().triangles[h.prim];
            using K = WatertightKernel<double>;
            const auto rec =
                K::prepare(vertices_d_[tri[0]], vertices_d_[tri[1]], vertices_d_[tri[2]]);
            Crossing<double> c;
            if (K::intersect(rec, r, K::prepare(r), std::numeric_limits<double>::infinity(), c))
                out = {c.t, c.u, c.v, h.prim};
        }
        t[i] = out.t;
        u[i] = out.u;
        v[i] = out.v;
        if (points) {
            const Vec3d p = h.found() ? r.org + r.dir * out.t : Vec3d{NAN, NAN, NAN};
            points[3 * i] = p.x, points[3 * i + 1] = p.y, points[3 * i + 2] = p.z;
        }
    }

    void store_normal(const Hit& h, float* n) const noexcept {
        if (!h.found()) {
            n[0] = n[1] = n[2] = NAN;
            return;
        }
        const auto c = scene_->mesh().corners(h.prim);
        Vec3d g = cross(Vec3d(c[1]) - Vec3d(c[0]), Vec3d(c[2]) - Vec3d(c[0]));
        g = g / std::sqrt(dot(g, g));
        n[0] = float(g.x), n[1] = float(g.y), n[2] = float(g.z);
    }

    std::shared_ptr<Scene> scene_;
    std::vector<Vec3d> vertices_d_; ///< the vertices as given, when given in float64
};

PyScene load(const std::string& path, const std::string& accel, const std::string& kernel,
             const std::string& bvh_quality) {
    const SceneOptions opt = PyScene::parse_options(accel, kernel, bvh_quality);
    Expected<TriangleMesh> mesh = [&] {
        py::gil_scoped_release release;
        return load_mesh(path);
    }();
    if (!mesh) {
        const std::string msg = mesh.error().to_string();
        if (mesh.error().message.rfind("cannot open", 0) == 0) {
            PyErr_SetString(PyExc_FileNotFoundError, msg.c_str());
            throw py::error_already_set();
        }
        value_error(msg);
    }
    return PyScene(std::move(*mesh), opt);
}

py::array image_array(const Image& img) {
    py::array_t<float> out({py::ssize_t(img.height), py::ssize_t(img.width), py::ssize_t(3)});
    std::memcpy(out.mutable_data(), img.pixels.data(), img.pixels.size() * sizeof(Vec3));
    return out;
}

/// Renders a scene file; `settings` maps RenderOptions names to their text.
py::object render_file(const std::string& path, const std::map<std::string, std::string>& settings,
                       bool with_aovs) {
    RenderOptions ro;
    for (const auto& [k, v] : settings)
        if (auto e = ro.set(k, v))
            value_error(*e);
    std::optional<RenderScene> scene;
    std::optional<Error> error;
    RenderResult result;
    std::string file_settings;
    std::vector<std::string> warnings;
    {
        py::gil_scoped_release release;
        auto desc = load_scene_desc(path, {}, &file_settings);
        if (!desc) {
            error = desc.error();
        } else if (auto e =
                       apply_scene_settings(file_settings, path, ro, [&](const std::string& k) {
                           return settings.count(k) > 0;
                       })) {
            error = *e;
        } else {
            auto built = RenderScene::build(*desc);
            if (!built) {
                error = built.error();
                error->path = path;
            } else {
                scene.emplace(std::move(*built));
                warnings = scene->warnings();
            }
        }
    }
    if (error) {
        if (error->message.rfind("cannot open", 0) == 0) {
            PyErr_SetString(PyExc_FileNotFoundError, error->to_string().c_str());
            throw py::error_already_set();
        }
        value_error(error->to_string());
    }
    for (const std::string& w : warnings)
        PyErr_WarnEx(PyExc_RuntimeWarning, w.c_str(), 1);
    std::optional<Camera> camera;
    try {
        camera.emplace(make_camera(*scene, ro));
    } catch (const std::invalid_argument& e) {
        value_error(e.what());
    }
    RenderSettings st = make_settings(ro);
    st.cancelled = [] { // Ctrl-C in Python stops the render too
        py::gil_scoped_acquire gil;
        return PyErr_CheckSignals() != 0;
    };
    {
        py::gil_scoped_release release;
        result = render(*scene, *camera, st);
    }
    if (PyErr_Occurred())
        throw py::error_already_set();
    const float scale = std::exp2(ro.exposure);
    for (Vec3& p : result.color.pixels)
        p = p * scale;
    py::array color = image_array(result.color);
    if (!with_aovs)
        return color;
    py::dict aovs;
    for (const auto& [name, img] : {std::pair<const char*, const Image*>{"albedo", &result.albedo},
                                    {"normal", &result.normal},
                                    {"depth", &result.depth},
                                    {"heat", &result.heat}})
        if (!img->pixels.empty())
            aovs[name] = image_array(*img);
    aovs["samples"] = result.samples;
    aovs["seconds"] = result.seconds;
    aovs["rays"] = result.rays;
    return py::make_tuple(color, aovs);
}

} // namespace

PYBIND11_MODULE(_tritrace, m) {
    m.doc() = "tritrace: watertight ray-triangle queries on a BVH (native part)";
    py::class_<PyScene>(m, "_Scene")
        .def(py::init<py::handle, py::handle, std::string, std::string, std::string>(),
             py::arg("vertices"), py::arg("faces"), py::arg("accel") = "bvh",
             py::arg("kernel") = "watertight", py::arg("bvh_quality") = "medium")
        .def_property_readonly("vertices", &PyScene::vertices)
        .def_property_readonly("faces", &PyScene::faces)
        .def_property_readonly("triangle_count",
                               [](const PyScene& s) { return s.scene().mesh().triangle_count(); })
        .def_property_readonly("vertex_count",
                               [](const PyScene& s) { return s.scene().mesh().vertex_count(); })
        .def_property_readonly("build_ms", [](const PyScene& s) { return s.scene().build_ms(); })
        .def_property_readonly("memory_bytes",
                               [](const PyScene& s) { return s.scene().accel_memory_bytes(); })
        .def_property_readonly("double_precision", &PyScene::is_double)
        .def_property_readonly(
            "accel",
            [](const PyScene& s) { return std::string(to_string(s.scene().options().accel)); })
        .def_property_readonly(
            "kernel",
            [](const PyScene& s) { return std::string(to_string(s.scene().options().kernel)); })
        .def_property_readonly("bounds",
                               [](const PyScene& s) {
                                   const Aabb b = s.scene().mesh().bounds();
                                   return py::make_tuple(py::make_tuple(b.lo.x, b.lo.y, b.lo.z),
                                                         py::make_tuple(b.hi.x, b.hi.y, b.hi.z));
                               })
        .def("intersect", &PyScene::intersect)
        .def("occluded", &PyScene::occluded)
        .def("intersect_all", &PyScene::intersect_all)
        .def("contains", &PyScene::contains)
        .def("_time_batch", &PyScene::time_batch);
    m.def("_load", &load, py::arg("path"), py::arg("accel") = "bvh",
          py::arg("kernel") = "watertight", py::arg("bvh_quality") = "medium");
    m.def("hardware_threads", &hardware_threads);
    m.def("_render", &render_file, py::arg("path"), py::arg("settings"), py::arg("with_aovs"));
}

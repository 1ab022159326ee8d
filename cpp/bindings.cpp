// bindings.cpp - the Python API of the kernel: bind_kernel() defines every
// function and class of a module lentis._core* (module.cpp creates the module;
// CMakeLists.txt and lentis/_native.py say which modules there are).
//
// Compiled once per precision, for the baseline instruction set, and linked
// into every module of that precision: it runs once per call from Python, so
// the wider instruction sets would gain it nothing, and compiling it once per
// module was most of the build. What depends on a module's instruction set
// (its name, its vector extensions) is module.cpp's, compiled with the
// module's flags. The kernel's types must therefore have one layout whatever
// the flags: layout.hpp's fingerprint, compiled into both, is compared when
// the module loads.
//
// Python (lentis.scene) validates every field, once, and builds a _core.Scene
// through the add_* calls below. These only bind: they check what Python
// cannot know or what would make the kernel read out of bounds (the range of
// the module's Real, material indices, array shapes, the film size) and
// raise ValueError for it, never abort; a value that is merely unphysical
// (a negative radius or aperture, a fov of 200) is the dataclasses' to
// refuse, and through this private API gives a wrong image, not a crash. Renders
// run on worker threads with the GIL released; the calling thread polls for
// KeyboardInterrupt and progress every 50 ms, and a cancelled or interrupted
// render joins every worker before the exception propagates.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <stdexcept>
#include <string>

#include "aovs.hpp"
#include "cpu.hpp"
#include "bind.hpp"
#include "layout.hpp"
#include "queries.hpp"
#include "render.hpp"

namespace py = pybind11;
using namespace lentis;

namespace {

struct RenderCancelled : std::exception {
    const char* what() const noexcept override { return "render cancelled"; }
};

// The Python class a RenderCancelled becomes (set by lentis._native).
PyObject*& cancelled_type() {
    static PyObject* type = PyExc_RuntimeError;
    return type;
}

using A3 = std::array<double, 3>;

void check_finite(double v, const char* field) {
    if (!std::isfinite(v)) throw py::value_error(std::string(field) + " must be finite");
}
// v in the kernel's precision: finite, and not a non-zero that float flushes
// to zero (precision="auto" keeps such scenes in double: python/lentis/precision.py)
Real real(double v, const char* field) {
    check_finite(v, field);
    const Real r = Real(v);
    if (!std::isfinite(r) || (v != 0 && r == 0))
        throw py::value_error(std::string(field) + " = " + std::to_string(v) + " is outside the range of " +
                              kPrecisionName + " (use precision=\"double\")");
    return r;
}
// a vector's components: finite in Real (a component float flushes to zero,
// such as a direction's 1e-17 of rounding, is harmless)
Vec3 vec(const A3& a, const char* field) {
    Vec3 v{Real(a[0]), Real(a[1]), Real(a[2])};
    for (int i = 0; i < 3; ++i)
        if (!std::isfinite(v[i])) real(a[i], field);  // (throws: non-finite or beyond Real's range)
    return v;
}
void check_material(const Scene& s, int m, const char* field) {
    if (m < 0 || m >= int(s.materials.size()))
        throw py::value_error(std::string(field) + ": material index out of range");
}

py::tuple to_tuple(Vec3 v) { return py::make_tuple(v.x, v.y, v.z); }

// f(points, n, out) of the (x, y, z) rows of an (N, 3) array, into a float64 array of N
template <class F>
py::array_t<double> map_points(const py::array_t<double, py::array::c_style | py::array::forcecast>& p, F&& f) {
    if (p.ndim() != 2 || p.shape(1) != 3) throw py::value_error("points must have shape (N, 3)");
    py::array_t<double> out(p.shape(0));
    f(p.data(), size_t(p.shape(0)), out.mutable_data());
    return out;
}

// The buffers of a render pass checked against the film: the accumulation
// buffer and sample range, and the optional adaptive mask and even-sample
// buffer (the arrays keep their data alive for the pass).
struct PassBuffers {
    py::array_t<uint8_t, py::array::c_style | py::array::forcecast> mask;
    py::array_t<double, py::array::c_style> even;
    const uint8_t* active = nullptr;
    double* even_data = nullptr;
};

PassBuffers pass_buffers(const Camera& c, const py::array_t<double, py::array::c_style>& accum,
                         uint32_t sample_begin, uint32_t sample_end, const py::object& active,
                         const py::object& accum_even) {
    if (accum.ndim() != 3 || accum.shape(0) != c.height || accum.shape(1) != c.width || accum.shape(2) != 3)
        throw py::value_error("accumulation buffer must have shape (height, width, 3)");
    if (sample_end < sample_begin) throw py::value_error("sample range is reversed");
    PassBuffers b;
    if (!active.is_none()) {
        b.mask = py::array_t<uint8_t, py::array::c_style | py::array::forcecast>(active);
        if (b.mask.size() != py::ssize_t(c.width) * c.height)
            throw py::value_error("active mask must have shape (height, width)");
        b.active = b.mask.data();
    }
    if (!accum_even.is_none()) {
        b.even = accum_even.cast<py::array_t<double, py::array::c_style>>();
        if (b.even.ndim() != 3 || b.even.shape(0) != c.height || b.even.shape(1) != c.width || b.even.shape(2) != 3)
            throw py::value_error("even accumulation buffer must have shape (height, width, 3)");
        b.even_data = b.even.mutable_data();
    }
    return b;
}

// Runs a render job (RenderJob or AovJob) to the end, polling for
// KeyboardInterrupt and progress; returns its counters.
template <class Job>
py::dict run_job(Job& job, const py::object& progress) {
    {
        py::gil_scoped_release release;
        job.start();
    }
    for (;;) {
        bool finished;
        {
            py::gil_scoped_release release;
            finished = job.wait_for(50);
        }
        bool stop = false;
        if (PyErr_CheckSignals() != 0) {
            job.cancel();
            { py::gil_scoped_release release; try { job.join(); } catch (...) {} }
            throw py::error_already_set();
        }
        if (!progress.is_none()) {
            py::object r;
            try {
                r = progress(job.tiles_done(), job.tiles_total());
            } catch (...) {
                job.cancel();
                { py::gil_scoped_release release; try { job.join(); } catch (...) {} }
                throw;
            }
            stop = py::bool_(r);
        }
        if (stop) {
            job.cancel();
            { py::gil_scoped_release release; try { job.join(); } catch (...) {} }
            throw RenderCancelled();
        }
        if (finished) break;
    }
    {
        py::gil_scoped_release release;
        job.join();
    }
    py::dict out;
    out["nonfinite"] = job.nonfinite();
    out["unresolved"] = job.unresolved();
    return out;
}

std::string compiler_name() {
#if defined(__clang__)
    return std::string("clang ") + __clang_version__;
#elif defined(__GNUC__)
    return std::string("gcc ") + __VERSION__;
#else
    return "unknown";
#endif
}


}  // namespace

namespace {

// The module's state: the cancelled-render type, the build's constants, the CPU.
void bind_module_state(py::module_& m) {
    m.doc() = "lentis ray-tracing kernel";
    // Every type is module-local: the per-ISA modules register the same C++
    // types and may be loaded side by side (lentis picks one per scene). A
    // cancelled render raises the one Python class lentis._native hands every
    // module (RuntimeError until then).
    m.def("_set_cancelled_type", [](py::object cls) {
        if (!PyType_Check(cls.ptr()) || !PyObject_IsSubclass(cls.ptr(), PyExc_Exception))
            throw py::value_error("the cancelled type must be an exception class");
        cls.inc_ref();  // kept for the life of the process (no teardown-order hazard)
        cancelled_type() = cls.ptr();
    });
    py::register_local_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const RenderCancelled& e) {
            PyErr_SetString(cancelled_type(), e.what());
        }
    });
    m.attr("PRECISION") = kPrecisionName;
    m.attr("LAYOUT") = kernel_layout();  // (cpp/layout.hpp; tests/test_build.py compiles it for every ISA)
    m.attr("PACKETS") = packets_built();
    m.attr("LANES") = packet_lanes();  // (the kernel's, not this file's: compiled for the baseline)
    m.attr("COMPILER") = compiler_name();
    m.def("cpu_features", [] {
        py::dict f;
        for (const auto& [name, on] : cpu_features()) f[name.c_str()] = on;
        return f;
    },
          "The vector extensions this CPU and its operating system support, as {name: bool}.");
}

// The optics and texture functions that tests compare with their references.
void bind_functions(py::module_& m) {
    m.def("fresnel", [](double cos_i, double n1, double n2) {
        check_finite(cos_i, "cos_i");
        if (!(n1 > 0) || !(n2 > 0) || !std::isfinite(n1) || !std::isfinite(n2))
            throw py::value_error("ior must be positive and finite");
        if (cos_i < 0 || cos_i > 1) throw py::value_error("cos_i must be in [0, 1]");
        Real ct;
        Real F = fresnel_dielectric(Real(cos_i), Real(n1), Real(n2), &ct);
        return py::make_tuple(F, ct);
    }, py::arg("cos_i"), py::arg("n1"), py::arg("n2"),
       "Unpolarised Fresnel reflectance and transmitted cosine (0 under total internal reflection).");

    m.def("zone_table", [](int zones) {
        if (zones < 2 || zones > 4096) throw py::value_error("zones must be in [2, 4096]");
        blob_model::ZoneTable z = blob_model::zone_table(zones);
        return py::make_tuple(z.knot_y, z.slope, z.icept);
    }, py::arg("zones"),
       "The zone table for N zones: squared normalised radii of the N-1 zone spheres (N/k) and the "
       "slope and intercept of the piecewise-linear approximation of 1/y inside each.");

    m.def("perlin_noise", [](py::array_t<double, py::array::c_style | py::array::forcecast> p) {
        return map_points(p, noise_points);
    }, py::arg("points"), "Perlin's improved noise at each (x, y, z) row, as textures evaluate it.");

    m.def("turbulence", [](py::array_t<double, py::array::c_style | py::array::forcecast> p, double freq) {
        return map_points(p, [freq](const double* q, size_t n, double* o) { turbulence_points(q, n, freq, o); });
    }, py::arg("points"), py::arg("freq"),
       "The tutorial's turbulence sum (levels 1-9 of |noise(level freq q)| / level) at each texture-space row.");

    m.def("hardware_threads", [] { return std::max(1u, std::thread::hardware_concurrency()); });
}

void bind_enums(py::module_& m) {
    py::enum_<Projection>(m, "Projection", py::module_local())
        .value("perspective", Projection::Perspective).value("orthographic", Projection::Orthographic);
    py::enum_<FocusSurface>(m, "FocusSurface", py::module_local())
        .value("plane", FocusSurface::Plane).value("sphere", FocusSurface::Sphere);
    py::enum_<BlobMethod>(m, "BlobMethod", py::module_local()).value("zones", BlobMethod::Zones).value("exact", BlobMethod::Exact);
    py::enum_<SamplerKind>(m, "SamplerKind", py::module_local()).value("sobol", SamplerKind::Sobol).value("random", SamplerKind::Random);
    py::enum_<ShadowMode>(m, "ShadowMode", py::module_local())
        .value("opaque", ShadowMode::Opaque).value("transmissive", ShadowMode::Transmissive);
    py::enum_<TextureKind>(m, "TextureKind", py::module_local())
        .value("none", TextureKind::None).value("turbulence", TextureKind::Turbulence)
        .value("marble", TextureKind::Marble);
}

// Scene: the camera and the materials.
void bind_scene_setup(py::class_<Scene>& c) {
    c
        .def(py::init<>())
        .def_property("packets", [](const Scene& s) { return s.options.packets; },
                      [](Scene& s, bool on) { s.options.packets = on; },
                      "Trace eligible scenes' camera paths in packets (packet.hpp); the same image either way.")
        .def("set_camera", [](Scene& s, A3 pos, A3 fwd, A3 right, A3 up, int w, int h, Projection projection,
                              double tan_half_fov, double ortho_width, double aperture, double aperture_ratio,
                              double focus_distance, FocusSurface focus_surface, int blades, double blade_rotation) {
            if (w < 1 || h < 1) throw py::value_error("width and height must be >= 1");  // tile loops
            Camera& c = s.camera;
            c.position = vec(pos, "camera.position");
            c.fwd = vec(fwd, "camera.fwd"); c.right = vec(right, "camera.right"); c.up = vec(up, "camera.up");
            c.width = w; c.height = h;
            c.projection = projection;
            c.tan_half_fov = tan_half_fov;
            c.ortho_width = ortho_width;
            c.aperture = aperture;
            c.aperture_ratio = aperture_ratio;
            c.focus_distance = focus_distance;
            c.focus_surface = focus_surface;
            c.blades = blades;
            c.blade_rotation = blade_rotation;
        }, py::kw_only(), py::arg("position"), py::arg("fwd"), py::arg("right"), py::arg("up"), py::arg("width"),
           py::arg("height"), py::arg("projection"), py::arg("tan_half_fov"), py::arg("ortho_width"),
           py::arg("aperture"), py::arg("aperture_ratio"), py::arg("focus_distance"), py::arg("focus_surface"),
           py::arg("blades"), py::arg("blade_rotation"))
        .def("add_material", [](Scene& s, A3 diffuse, A3 diffuse2, TextureKind texture, double texture_scale,
                                const std::array<A3, 3>& texture_frame, double bump, double bump_scale,
                                A3 specular, double shininess, double reflection, double transmission,
                                double ior, A3 absorption) {
            Material mt;
            mt.diffuse = vec(diffuse, "material.diffuse");
            mt.diffuse2 = vec(diffuse2, "material.diffuse2");
            mt.texture = texture;
            mt.texture_scale = texture_scale; mt.bump = bump; mt.bump_scale = bump_scale;
            mt.texture_frame = {vec(texture_frame[0], "material.texture_frame"),
                                vec(texture_frame[1], "material.texture_frame"),
                                vec(texture_frame[2], "material.texture_frame")};
            mt.specular = vec(specular, "material.specular");
            mt.shininess = shininess; mt.reflection = reflection; mt.transmission = transmission;
            mt.ior = ior;
            mt.absorption = vec(absorption, "material.absorption");
            s.materials.push_back(mt);
            return int(s.materials.size()) - 1;
        }, py::kw_only(), py::arg("diffuse"), py::arg("diffuse2"), py::arg("texture"), py::arg("texture_scale"),
           py::arg("texture_frame"), py::arg("bump"), py::arg("bump_scale"), py::arg("specular"),
           py::arg("shininess"), py::arg("reflection"), py::arg("transmission"), py::arg("ior"),
           py::arg("absorption"));
}

// Scene: the shapes and the lights.
void bind_scene_objects(py::class_<Scene>& c) {
    c
        .def("add_sphere", [](Scene& s, A3 c, double r, int mat, int id) {
            check_material(s, mat, "sphere.material");
            const Real radius = real(r, "sphere.radius");
            s.shapes.spheres.push_back({vec(c, "sphere.center"), radius, mat, id, Real(1) / radius});
            s.dirty = true;
        }, py::kw_only(), py::arg("center"), py::arg("radius"), py::arg("material"), py::arg("object_id"))
        .def("add_plane", [](Scene& s, A3 p, A3 n, int mat, int id) {
            check_material(s, mat, "plane.material");
            Vec3 nn = normalize(vec(n, "plane.normal"));
            s.shapes.planes.push_back({vec(p, "plane.point"), nn, mat, id});
            s.dirty = true;
        }, py::kw_only(), py::arg("point"), py::arg("normal"), py::arg("material"), py::arg("object_id"))
        .def("add_blob", [](Scene& s, py::array_t<double, py::array::c_style | py::array::forcecast> centers,
                            py::array_t<double, py::array::c_style | py::array::forcecast> strengths,
                            double radius, double threshold, int zones, BlobMethod method, double tolerance,
                            int mat, int id) {
            check_material(s, mat, "blob.material");
            if (centers.ndim() != 2 || centers.shape(1) != 3 || centers.shape(0) < 1)
                throw py::value_error("blob.centers must have shape (N, 3) with N >= 1");
            if (strengths.ndim() != 1 || strengths.shape(0) != centers.shape(0))
                throw py::value_error("blob.strengths must have shape (N,)");
            if (!(radius > 0) || !std::isfinite(radius)) throw py::value_error("blob.radius must be > 0");
            if (!(threshold > 0) || !std::isfinite(threshold)) throw py::value_error("blob.threshold must be > 0");
            if (zones < 2 || zones > 4096) throw py::value_error("blob.zones must be in [2, 4096]");
            // The blob is computed in double in every module (shapes/blob_model.hpp),
            // so its values stay double; its lengths must still fit Real, the
            // precision of the hits it returns.
            blob_model::Spec spec;
            auto c = centers.unchecked<2>();
            auto st = strengths.unchecked<1>();
            spec.centers.reserve(size_t(centers.shape(0)));
            spec.strengths.reserve(size_t(centers.shape(0)));
            for (py::ssize_t i = 0; i < centers.shape(0); ++i) {
                A3 ci{c(i, 0), c(i, 1), c(i, 2)};
                vec(ci, "blob.centers");
                check_finite(st(i), "blob.strengths");
                spec.centers.push_back(ci);
                spec.strengths.push_back(st(i));
            }
            real(radius, "blob.radius");
            check_finite(tolerance, "blob.tolerance");
            spec.radius = radius;
            spec.threshold = threshold;
            spec.zones = zones;
            spec.method = method;
            spec.tolerance = tolerance;
            add_blob(s, std::move(spec), mat, id);
            s.dirty = true;
        }, py::kw_only(), py::arg("centers"), py::arg("strengths"), py::arg("radius"), py::arg("threshold"),
           py::arg("zones"), py::arg("method"), py::arg("tolerance"), py::arg("material"), py::arg("object_id"))
        .def("add_light", [](Scene& s, A3 p, A3 power, bool inverse_square) {
            s.lights.push_back({vec(p, "light.position"), vec(power, "light.color"), inverse_square});
        }, py::kw_only(), py::arg("position"), py::arg("power"), py::arg("inverse_square"));
}

// Scene: the environment (set and looked up) and the transport options.
void bind_scene_environment(py::class_<Scene>& c) {
    c
        .def("set_environment_constant", [](Scene& s, A3 c) {
            s.env = Environment{}; s.env.kind = EnvKind::Constant; s.env.color = vec(c, "environment.color");
        }, py::kw_only(), py::arg("color"))
        .def("set_environment_image", [](Scene& s, py::array_t<float, py::array::c_style | py::array::forcecast> img,
                                         bool cubemap, double scale) {
            Environment e;
            if (cubemap) {
                if (img.ndim() != 4 || img.shape(0) != 6 || img.shape(1) != img.shape(2) || img.shape(3) != 3 || img.shape(1) < 1)
                    throw py::value_error("environment cube map must have shape (6, S, S, 3)");
                e.kind = EnvKind::CubeMap; e.height = e.width = int(img.shape(1));
            } else {
                if (img.ndim() != 3 || img.shape(2) != 3 || img.shape(0) < 1 || img.shape(1) < 1)
                    throw py::value_error("environment image must have shape (H, W, 3)");
                e.kind = EnvKind::LatLong; e.height = int(img.shape(0)); e.width = int(img.shape(1));
            }
            e.texels.assign(img.data(), img.data() + img.size());
            e.scale = scale;
            s.env = std::move(e);
        }, py::kw_only(), py::arg("image"), py::arg("cubemap"), py::arg("scale"))
        .def("set_environment_sky", [](Scene& s, A3 zenith, A3 horizon, A3 ground, A3 sun_dir, A3 sun_color, double sun_cos) {
            Environment e; e.kind = EnvKind::Sky;
            e.zenith = vec(zenith, "sky.zenith"); e.horizon = vec(horizon, "sky.horizon"); e.ground = vec(ground, "sky.ground");
            e.sun_dir = normalize(vec(sun_dir, "sky.sun_direction")); e.sun_color = vec(sun_color, "sky.sun_color");
            e.sun_cos = sun_cos;
            s.env = std::move(e);
        }, py::kw_only(), py::arg("zenith"), py::arg("horizon"), py::arg("ground"), py::arg("sun_direction"),
           py::arg("sun_color"), py::arg("sun_cos"))
        .def("set_options", [](Scene& s, int max_depth, int rr_depth, SamplerKind sampler, ShadowMode shadows) {
            s.options.max_depth = max_depth; s.options.rr_depth = std::max(1, rr_depth);
            s.options.sampler = sampler; s.options.shadows = shadows;
        }, py::kw_only(), py::arg("max_depth"), py::arg("rr_depth"), py::arg("sampler"), py::arg("shadows"))
        .def("environment_many", [](const Scene& s, py::array_t<double, py::array::c_style | py::array::forcecast> d) {
            if (d.ndim() != 2 || d.shape(1) != 3) throw py::value_error("directions must have shape (N, 3)");
            const py::ssize_t n = d.shape(0);
            const double* dp = d.data();
            for (py::ssize_t i = 0; i < 3 * n; ++i)
                if (!std::isfinite(dp[i])) throw py::value_error("directions must be finite");
            py::array_t<double> out({n, py::ssize_t(3)});
            double* o = out.mutable_data();
            if (!environment_rays(s, dp, size_t(n), o)) throw py::value_error("directions must be non-zero");
            return out;
        }, "Environment radiance along many directions (unit-normalised), (N, 3) float64.");
}

// Scene: render passes (images and AOVs).
void bind_scene_rendering(py::class_<Scene>& c) {
    c
        .def("render_pass", [](Scene& s, py::array_t<double, py::array::c_style> accum,
                               uint32_t sample_begin, uint32_t sample_end, uint64_t seed, int threads,
                               py::object progress, py::object active, py::object accum_even) {
            if (s.dirty) prepare_scene(s);
            const Camera& c = s.camera;
            PassBuffers bufs = pass_buffers(c, accum, sample_begin, sample_end, active, accum_even);
            PassSettings st;
            st.sample_begin = sample_begin; st.sample_end = sample_end; st.seed = seed;
            st.threads = std::max(1, threads);
            st.active = bufs.active; st.accum_even = bufs.even_data;
            RenderJob job(s, accum.mutable_data(), st);
            py::dict out = run_job(job, progress);
            out["packets"] = job.packets();
            out["packets_at_depth"] = job.packets_at();          // (empty without packets)
            out["lanes_alive_at_depth"] = job.lanes_alive_at();
            return out;
        }, py::arg("accum"), py::kw_only(), py::arg("sample_begin"), py::arg("sample_end"), py::arg("seed"),
           py::arg("threads"), py::arg("progress") = py::none(), py::arg("active") = py::none(),
           py::arg("accum_even") = py::none())
        .def("render_aovs", [](Scene& s, bool features) {
            if (s.dirty) prepare_scene(s);
            const Camera& c = s.camera;
            py::array_t<float> depth({c.height, c.width});
            py::array_t<float> normal({c.height, c.width, 3});
            py::array_t<int32_t> object({c.height, c.width});
            py::array_t<float> albedo(features ? std::vector<py::ssize_t>{c.height, c.width, 3}
                                               : std::vector<py::ssize_t>{0});
            py::array_t<float> fnormal(features ? std::vector<py::ssize_t>{c.height, c.width, 3}
                                                : std::vector<py::ssize_t>{0});
            float* ap = features ? albedo.mutable_data() : nullptr;
            float* fp = features ? fnormal.mutable_data() : nullptr;
            {
                py::gil_scoped_release release;
                centre_aovs(s, depth.mutable_data(), normal.mutable_data(), object.mutable_data(), ap, fp);
            }
            return py::make_tuple(depth, normal, object, albedo, fnormal);
        }, py::kw_only(), py::arg("features") = false,
           "Centre-ray AOVs (depth, normal, object, albedo, feature normal; the last two empty unless "
           "features=True).")
        .def("render_aov_pass", [](Scene& s, py::array_t<double, py::array::c_style> accum,
                                   py::array_t<double, py::array::c_style> aov, uint32_t sample_begin,
                                   uint32_t sample_end, uint64_t seed, int threads, bool jitter, bool first_normal,
                                   py::object progress, py::object active, py::object accum_even) {
            if (s.dirty) prepare_scene(s);
            const Camera& c = s.camera;
            if (aov.ndim() != 3 || aov.shape(0) != c.height || aov.shape(1) != c.width || aov.shape(2) != kAovChannels)
                throw py::value_error("AOV buffer must have shape (height, width, " + std::to_string(kAovChannels) + ")");
            PassBuffers bufs = pass_buffers(c, accum, sample_begin, sample_end, active, accum_even);
            AovSettings st;
            st.sample_begin = sample_begin; st.sample_end = sample_end; st.seed = seed;
            st.threads = std::max(1, threads); st.jitter = jitter; st.first_normal = first_normal;
            st.active = bufs.active; st.accum_even = bufs.even_data;
            AovJob job(s, accum.mutable_data(), aov.mutable_data(), st);
            return run_job(job, progress);
        }, py::arg("accum"), py::arg("aov"), py::kw_only(), py::arg("sample_begin"), py::arg("sample_end"),
           py::arg("seed"), py::arg("threads"), py::arg("jitter"), py::arg("first_normal"),
           py::arg("progress") = py::none(), py::arg("active") = py::none(), py::arg("accum_even") = py::none(),
           "render_pass that also adds each sample's AOV features (aovs.hpp) into `aov`.");
}

// Scene: rays and paths asked from Python.
void bind_scene_queries(py::class_<Scene>& c) {
    c
        .def("intersect", [](Scene& s, A3 o, A3 d) -> py::object {
            if (s.dirty) prepare_scene(s);
            Ray r{vec(o, "origin"), normalize(vec(d, "direction"))};
            if (length_sq(r.d) == 0) throw py::value_error("direction must be non-zero");
            Hit h;
            if (!intersect_ray(s, r, h)) return py::none();
            return py::make_tuple(h.t, s.object_of(h), to_tuple(h.p), to_tuple(h.ng));
        }, "Closest hit (t, object_id, point, outward normal) of a ray, or None.")
        .def("intersect_many", [](Scene& s, py::array_t<double, py::array::c_style | py::array::forcecast> o,
                                  py::array_t<double, py::array::c_style | py::array::forcecast> d,
                                  bool report) -> py::tuple {
            if (s.dirty) prepare_scene(s);
            if (o.ndim() != 2 || o.shape(1) != 3 || d.ndim() != 2 || d.shape(1) != 3 || o.shape(0) != d.shape(0))
                throw py::value_error("origins and directions must both have shape (N, 3)");
            const py::ssize_t n = o.shape(0);
            py::array_t<double> t(n);
            py::array_t<int32_t> obj(n);
            const double* op = o.data(); const double* dp = d.data();
            for (py::ssize_t i = 0; i < 3 * n; ++i)
                if (!std::isfinite(op[i]) || !std::isfinite(dp[i])) throw py::value_error("rays must be finite");
            double* tp = t.mutable_data(); int32_t* ob = obj.mutable_data();
            long long unresolved = 0;
            {
                py::gil_scoped_release release;
                unresolved = intersect_rays(s, op, dp, size_t(n), tp, ob);
            }
            if (report) return py::make_tuple(t, obj, unresolved);
            return py::make_tuple(t, obj);
        }, py::arg("origins"), py::arg("directions"), py::arg("report") = false,
           "Closest-hit distances (inf on a miss) and object ids of many rays (unit-normalised directions); "
           "with report=True also the number of rays an exact blob gave up on (returned as misses).")
        .def("trace_path", [](Scene& s, double px, double py_, uint64_t seed, uint32_t sample) {
            if (s.dirty) prepare_scene(s);
            const Camera& c = s.camera;
            if (!(px >= 0 && px < c.width && py_ >= 0 && py_ < c.height))
                throw py::value_error("pixel must lie on the film");
            std::vector<PathVertex> rec;
            Color L = trace_camera_path(s, px, py_, seed, sample, rec);
            py::list out;
            for (const auto& v : rec) {
                py::dict d;
                d["origin"] = to_tuple(v.origin); d["direction"] = to_tuple(v.direction);
                d["t"] = v.t; d["point"] = to_tuple(v.p); d["normal"] = to_tuple(v.n);
                d["object"] = v.object; d["event"] = event_name(v.event);
                d["n1"] = v.n1; d["n2"] = v.n2; d["fresnel"] = v.fresnel;
                d["throughput"] = to_tuple(v.throughput);
                out.append(d);
            }
            return py::make_tuple(to_tuple(L), out);
        });
}

// Scene: a blob's field, summed or through its source tree.
void bind_scene_fields(py::class_<Scene>& c) {
    c
        .def("field", [](const Scene& s, int blob, A3 p) {
            const auto& blobs = s.shapes.blobs;
            if (blob < 0 || blob >= int(blobs.size())) throw py::value_error("blob index out of range");
            return blob_field(s, blob, vec(p, "point")) * blobs[blob].threshold;
        }, "The field (zone approximation or exact, per the blob's method) at a point.")
        .def("far_field", [](const Scene& s, int blob, A3 p, double rel, bool gradient) {
            const auto& blobs = s.shapes.blobs;
            if (blob < 0 || blob >= int(blobs.size())) throw py::value_error("blob index out of range");
            if (!(rel > 0) || !std::isfinite(rel)) throw py::value_error("rel must be > 0");
            const blob_model::Far f = blob_far_field(s, blob, vec(p, "point"), rel, gradient);
            const double T = blobs[blob].threshold;
            py::dict d;
            d["f"] = f.f * T; d["f_err"] = f.f_err * T;
            d["g"] = py::make_tuple(f.g[0] * T, f.g[1] * T, f.g[2] * T); d["g_err"] = f.g_err * T;
            d["visits"] = f.visits; d["exact"] = f.exact;
            return d;
        }, "The TRUE field and its gradient at a point through the source tree (shapes/blob_far.hpp), "
           "with bounds of their errors: nodes opened until the gradient (gradient=True) or the field "
           "is within rel of its magnitude.", py::kw_only(), py::arg("blob"), py::arg("point"), py::arg("rel"),
           py::arg("gradient") = true);
}

void bind_kernel(py::module_& m) {
    bind_module_state(m);
    bind_functions(m);
    bind_enums(m);
    py::class_<Scene> scene(m, "Scene", py::module_local());
    for (auto bind : {bind_scene_setup, bind_scene_objects, bind_scene_environment, bind_scene_rendering,
                      bind_scene_queries, bind_scene_fields})
        bind(scene);
}

}  // namespace

// What PYBIND11_MODULE would write, for a name given at run time: the
// Python version check, then a single-phase module.
PyObject* lentis::create_module(const char* name, const char* isa, const char* const* extensions) {
    PYBIND11_CHECK_PYTHON_VERSION
    try {
        py::detail::get_internals();
        if (kernel_layout() != layout_fingerprint())
            throw py::import_error(std::string(name) + ": its bindings were compiled with another layout of "
                                   "the kernel's types than its kernel (cpp/layout.hpp)");
        static PyModuleDef def;  // (one per module: each links its own copy of this file)
        auto m = py::module_::create_extension_module(name, nullptr, &def);
        bind_kernel(m);
        m.attr("ISA") = isa;
        py::list ext;
        for (const char* const* e = extensions; *e; ++e) ext.append(*e);
        m.attr("VECTOR_EXTENSIONS") = ext;
        return m.ptr();
    }
    PYBIND11_CATCH_INIT_EXCEPTIONS
    return nullptr;
}

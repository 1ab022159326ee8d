// material.hpp - surface description and the optics of a dielectric interface.
//
// One roulette for every material (the tutorial's page-4 rule): at a hit
// the path follows the mirror with probability P_r, refracts with P_t, and
// is shaded locally (Lambert + Blinn-Phong under the point lights) with the
// rest, each branch with weight 1, so the estimator is unbiased and no
// coefficient is applied twice. Opaque (ior == 0): P_r = reflection, P_t =
// 0, so a perfect mirror shows only what it reflects (no highlight).
// Dielectric (ior > 0): with the exact unpolarised Fresnel reflectance F,
// P_r = reflection*F and P_t = transmission*(1-F).
#pragma once

#include "math.hpp"
#include "texture.hpp"

LENTIS_NAMESPACE_BEGIN

// Every field is set from lentis.Material (python/lentis/scene.py, where the
// defaults live): the initialisers here are neutral values, not defaults.
struct Material {
    Color diffuse{0, 0, 0};
    Color diffuse2{0, 0, 0};  // second colour of a procedural texture
    TextureKind texture = TextureKind::None;
    Real texture_scale = 1.0;  // noise frequency, 1 / scene units
    Real bump = 0.0;           // 0..1, tutorial-style noise bump
    Real bump_scale = 1.0;     // bump noise frequency, 1 / scene units
    Color specular{0, 0, 0};
    Real shininess = 1;
    Real reflection = 0;
    Real transmission = 0;
    Real ior = 0;              // 0: opaque
    Color absorption{0, 0, 0};   // Beer-Lambert sigma_a, 1 / scene units (dielectrics)
    TextureFrame texture_frame;  // where texture and bump noise are evaluated

    bool dielectric() const { return ior > 0; }

    // Probabilities of the mirror and the refracted branch at a hit whose
    // Fresnel reflectance is F (unused for opaque materials): see the
    // lane-generic reflect_probability / transmit_probability below.
    Real p_reflect(Real F) const;
    Real p_transmit(Real F) const;

    // The tutorial's blend w d1 + (1 - w) d2 with its unclamped turbulence
    // weight (w up to 2.83). Where that extrapolation turns a channel
    // negative (d2 above d1 there) the channel is floored at 0: the one
    // guard kept, since a negative albedo would emit negative light.
    Color albedo(Vec3 p) const {
        if (texture == TextureKind::None) return diffuse;
        Real w = texture_weight(texture, texture_frame.to_texture(p), texture_scale);
        Color c = w * diffuse + (1 - w) * diffuse2;
        return {std::max(Real(0.0), c.x), std::max(Real(0.0), c.y), std::max(Real(0.0), c.z)};
    }
};

// The roulette's probabilities of the mirror and of the refracted branch
// (header), in one path or in lanes (T Real or vreal, M its mask).
template <class T, class M>
inline T reflect_probability(M dielectric, T reflection, T F) { return vsel(dielectric, reflection * F, reflection); }
template <class T, class M>
inline T transmit_probability(M dielectric, T transmission, T F) {
    return vsel(dielectric, transmission * (Real(1) - F), bc<T>(0));
}
inline Real Material::p_reflect(Real F) const { return reflect_probability(dielectric(), reflection, F); }
inline Real Material::p_transmit(Real F) const { return transmit_probability(dielectric(), transmission, F); }

// Unpolarised Fresnel reflectance for light meeting an interface from medium
// n1 into medium n2 at incidence cosine cos_i in [0, 1] (exact, both
// polarisations averaged). Returns 1 past the critical angle, with cos_t =
// 0. At n1 == n2 the result is exactly 0 (cos_t == cos_i), with no special
// case. T is Real (one path) or vreal (lanes), as in math.hpp.
template <class T>
inline T fresnel_dielectric(T cos_i, T n1, T n2, T& cos_t_out) {
    cos_i = vmin(bc<T>(1), vmax(bc<T>(0), cos_i));
    const T eta = n1 / n2;
    // cos_t^2 = 1 - eta^2 sin_i^2 written as (1 - eta^2) + eta^2 cos_i^2: exact
    // (= cos_i^2) at eta = 1, so index-matched interfaces never report TIR,
    // even at grazing incidence
    const T cos2_t = (Real(1) - eta * eta) + eta * eta * cos_i * cos_i;
    const mask_t<T> tir = (cos2_t < Real(0)) | ((cos2_t == Real(0)) & (eta != Real(1)));
    cos_t_out = bc<T>(0);
    if (all_lanes(tir)) return bc<T>(1);
    const T cos_t = vsqrt(cos2_t);
    cos_t_out = vsel(tir, bc<T>(0), cos_t);
    const T ds = eta * cos_i + cos_t;
    const T rs = (eta * cos_i - cos_t) / ds;
    const T rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    T F = Real(0.5) * (rs * rs + rp * rp);
    F = vsel(ds > Real(0), F, bc<T>(1));       // cos_i = cos_t = 0: grazing limit
    F = vsel(eta == Real(1), bc<T>(0), F);
    return vsel(tir, bc<T>(1), F);
}
inline Real fresnel_dielectric(Real cos_i, Real n1, Real n2, Real* cos_t_out = nullptr) {
    Real cos_t;
    const Real F = fresnel_dielectric<Real>(cos_i, n1, n2, cos_t);
    if (cos_t_out) *cos_t_out = cos_t;
    return F;
}

// Mirror direction of unit d about unit n (V: Vec3, or VecN for lanes).
template <class V>
inline V reflect(const V& d, const V& n) { return d - (Real(2) * dot(d, n)) * n; }

// Snell refraction of unit d through unit normal n facing the incoming side
// (dot(d, n) < 0), eta = n1 / n2, given cos_t from fresnel_dielectric.
template <class V, class T>
inline V refract(const V& d, const V& n, T eta, T cos_t) {
    const T cos_i = -dot(d, n);
    // unit in exact arithmetic (Snell), so only rounding is left to remove
    return renormalize(eta * d + (eta * cos_i - cos_t) * n);
}

LENTIS_NAMESPACE_END

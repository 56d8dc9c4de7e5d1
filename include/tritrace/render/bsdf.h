// SPDX-License-Identifier: MIT
// Bsdf: the scattering function at one shading point, built from a MaterialDesc. One of
//  * opaque: a Lambert lobe plus a GGX specular lobe (a conductor when metallic, a dielectric
//    coat otherwise), each optional; a perfect mirror when the roughness is ~0;
//  * glass: a dielectric that reflects and refracts (smooth, or rough GGX after Walter et al.
//    2007), chosen per shading point with probability `transmission`.
// Directions are unit vectors pointing away from the surface. Values include no cosine.
#pragma once

#include <tritrace/render/sampling.h>

#include <optional>

namespace tritrace {

struct BsdfSample {
    Vec3 wi;
    Vec3 weight;   ///< f * |cos| / pdf
    float pdf = 0; ///< solid-angle density (1 for delta lobes; unused for MIS there)
    bool delta = false;
};

class Bsdf {
public:
    /// `ns` is the shading normal on the side of `ng` (the geometric normal facing wo);
    /// `entering` tells glass which side of the interface the ray is on.
    Bsdf(const Vec3& ns, const Vec3& ng, bool glass, bool entering, const Vec3& base_color,
         float metallic, float roughness, const std::optional<Vec3>& specular, float ior)
        : frame_(ns)
        , ng_(ng)
        , glass_(glass) {
        const float alpha = std::clamp(roughness * roughness, 0.0f, 1.0f);
        smooth_ = alpha < 1e-3f;
        ggx_ = {std::max(alpha, 1e-3f)};
        if (glass_) {
            eta_ = entering ? ior : 1 / ior;
            tint_ = base_color;
            return;
        }
        metallic = std::clamp(metallic, 0.0f, 1.0f);
        const Vec3 dielectric_f0 = specular.value_or(Vec3{0, 0, 0});
        f0_ = dielectric_f0 * (1 - metallic) + base_color * metallic;
        kd_ = base_color * (1 - metallic);
        has_spec_ = max_component(f0_) > 0;
    }

    /// Only delta lobes: light sampling cannot help.
    bool is_delta() const noexcept { return smooth_ && (glass_ || !(max_component(kd_) > 0)); }

    /// f(wo, wi) and the density sample() has for wi (0 for delta lobes).
    Vec3 eval(const Vec3& wo_w, const Vec3& wi_w, float& pdf) const noexcept {
        pdf = 0;
        const Vec3 wo = frame_.to_local(wo_w), wi = frame_.to_local(wi_w);
        if (glass_)
            return eval_glass(wo, wi, wi_w, pdf);
        // Reflection only: both sides above the shading and the geometric surface.
        if (wo.z <= 0 || wi.z <= 0 || dot(wi_w, ng_) <= 0)
            return {0, 0, 0};
        const float ps = spec_probability(wo);
        Vec3 f = kd_ * (kInvPi * diffuse_scale(wo));
        pdf = (1 - ps) * wi.z * kInvPi;
        if (has_spec_ && !smooth_) {
            const Vec3 m = normalize(wo + wi);
            const Vec3 F = fresnel_schlick(f0_, dot(wo, m));
            f = f + F * (ggx_.d(m) * ggx_.g2(wo, wi) / (4 * wo.z * wi.z));
            pdf += ps * ggx_.pdf_visible(wo, m) / (4 * dot(wo, m));
        }
        return f;
    }

    /// Samples wi with uniform numbers u0 (lobe choice), u1, u2.
    bool sample(const Vec3& wo_w, float u0, float u1, float u2, BsdfSample& s) const noexcept {
        const Vec3 wo = frame_.to_local(wo_w);
        if (wo.z <= 0)
            return false;
        if (glass_)
            return sample_glass(wo, u0, u1, u2, s);
        const float ps = spec_probability(wo);
        if (u0 < ps) {
            if (smooth_) {
                const Vec3 wi{-wo.x, -wo.y, wo.z};
                s.wi = frame_.to_world(wi);
                if (dot(s.wi, ng_) <= 0)
                    return false;
                s.weight = fresnel_schlick(f0_, wo.z) / ps;
                s.pdf = 1;
                s.delta = true;
                return true;
            }
            const Vec3 m = ggx_.sample_visible(wo, u1, u2);
            const Vec3 wi = reflect(wo, m);
            if (wi.z <= 0)
                return false;
            s.wi = frame_.to_world(wi);
        } else {
            s.wi = frame_.to_world(sample_cosine_hemisphere(u1, u2));
        }
        s.delta = false;
        const Vec3 f = eval(wo_w, s.wi, s.pdf);
        if (!(s.pdf > 0))
            return false;
        s.weight = f * (std::fabs(dot(s.wi, frame_.n)) / s.pdf);
        return true;
    }

private:
    float diffuse_scale(const Vec3& wo) const noexcept {
        return has_spec_ ? 1 - max_component(fresnel_schlick(f0_, wo.z)) : 1.0f;
    }
    float spec_probability(const Vec3& wo) const noexcept {
        if (!has_spec_)
            return 0;
        const float ws = luminance(fresnel_schlick(f0_, wo.z));
        const float wd = luminance(kd_) * diffuse_scale(wo);
        return ws + wd > 0 ? std::clamp(ws / (ws + wd), 0.0f, 1.0f) : 1.0f;
    }

    Vec3 eval_glass(const Vec3& wo, const Vec3& wi, const Vec3& wi_w, float& pdf) const noexcept {
        if (smooth_ || wo.z <= 0 || wi.z == 0)
            return {0, 0, 0};
        const bool reflect_side = wi.z > 0;
        // Geometric-side check: reflection stays on ng's side, transmission crosses it.
        if ((dot(wi_w, ng_) > 0) != reflect_side)
            return {0, 0, 0};
        const float etap = reflect_side ? 1 : eta_;
        Vec3 m = wi * etap + wo;
        if (!(dot(m, m) > 0))
            return {0, 0, 0};
        m = normalize(m);
        if (m.z < 0)
            m = -m;
        if (dot(m, wi) * wi.z < 0 || dot(m, wo) <= 0)
            return {0, 0, 0};
        const float F = fresnel_dielectric(dot(wo, m), eta_);
        if (reflect_side) {
            pdf = ggx_.pdf_visible(wo, m) / (4 * dot(wo, m)) * F;
            const float f = ggx_.d(m) * ggx_.g2(wo, wi) * F / (4 * wo.z * wi.z);
            return {f, f, f};
        }
        const float denom = dot(wi, m) + dot(wo, m) / etap;
        const float dwm_dwi = std::fabs(dot(wi, m)) / (denom * denom);
        pdf = ggx_.pdf_visible(wo, m) * dwm_dwi * (1 - F);
        const float ft = ggx_.d(m) * ggx_.g2(wo, wi) * (1 - F) *
                         std::fabs(dot(wi, m) * dot(wo, m) / (wi.z * wo.z * denom * denom)) /
                         (etap * etap);
        return tint_ * ft;
    }

    bool sample_glass(const Vec3& wo, float u0, float u1, float u2, BsdfSample& s) const noexcept {
        if (smooth_) {
            const float F = fresnel_dielectric(wo.z, eta_);
            Vec3 wi;
            if (u0 < F) {
                wi = {-wo.x, -wo.y, wo.z};
                s.weight = {1, 1, 1};
            } else {
                if (!refract(wo, {0, 0, 1}, eta_, wi))
                    return false;
                s.weight = tint_ * (1 / (eta_ * eta_));
            }
            s.wi = frame_.to_world(wi);
            if ((dot(s.wi, ng_) > 0) != (wi.z > 0))
                return false;
            s.pdf = 1;
            s.delta = true;
            return true;
        }
        const Vec3 m = ggx_.sample_visible(wo, u1, u2);
        const float F = fresnel_dielectric(dot(wo, m), eta_);
        Vec3 wi;
        if (u0 < F) {
            wi = reflect(wo, m);
            if (wi.z <= 0)
                return false;
        } else {
            if (!refract(wo, m, eta_, wi) || wi.z >= 0)
                return false;
        }
        s.wi = frame_.to_world(wi);
        s.delta = false;
        const Vec3 f = eval_glass(wo, wi, s.wi, s.pdf);
        if (!(s.pdf > 0))
            return false;
        s.weight = f * (std::fabs(wi.z) / s.pdf);
        return true;
    }

    Frame frame_;
    Vec3 ng_;
    bool glass_ = false, smooth_ = false, has_spec_ = false;
    Ggx ggx_{0.25f};
    Vec3 kd_{0, 0, 0}, f0_{0, 0, 0}, tint_{1, 1, 1};
    float eta_ = 1.5f;
};

} // namespace tritrace

use crate::common::{constant_volume, ortho_along_x};
use glam::Vec3;
use voxcast_core::{Lighting, Material, Pipeline, Preset, RenderSettings, Shader, render};

fn shader() -> Shader {
    Shader::new(&Lighting::default(), Vec3::new(-1.0, 0.0, 0.0), 1.0, 1.0)
}

both! {
    fn zero_gradient_gives_the_documented_flat_colour() {
        let s = shader();
        let m = Material::default();
        let rgb = Vec3::new(0.8, 0.4, 0.2);
        let flat = rgb * (m.ambient + m.diffuse);
        assert_eq!(s.shade(rgb, Vec3::ZERO), flat);
        assert_eq!(s.shade(rgb, Vec3::splat(1e-12)), flat);
        for g in [Vec3::splat(f32::NAN), Vec3::splat(f32::INFINITY), Vec3::new(f32::MIN_POSITIVE, 0.0, 0.0)] {
            assert!(s.shade(rgb, g).is_finite(), "{g}");
        }
    }

    fn shading_is_continuous_as_the_gradient_vanishes() {
        let s = shader();
        let rgb = Vec3::new(0.5, 0.5, 0.5);
        let dir = Vec3::new(0.0, 1.0, 0.0); // perpendicular to the light: darkest diffuse
        let tiny = s.shade(rgb, dir * 1e-5);
        let flat = s.shade(rgb, Vec3::ZERO);
        assert!((tiny - flat).abs().max_element() < 1e-3, "{tiny} vs {flat}");
        let strong = s.shade(rgb, dir * 10.0);
        assert!(strong.x < flat.x, "a surface edge-on to the light is darker than flat");
    }

    fn headlight_facing_surface_gets_full_diffuse_and_specular() {
        let s = shader();
        let m = Material::default();
        let rgb = Vec3::splat(0.5);
        let lit = s.shade(rgb, Vec3::new(5.0, 0.0, 0.0));
        let expect = (rgb * (m.ambient + m.diffuse) + Vec3::splat(m.specular)).min(Vec3::ONE);
        assert!((lit - expect).abs().max_element() < 1e-5, "{lit} vs {expect}");
        // Two-sided: the opposite gradient shades the same.
        assert_eq!(s.shade(rgb, Vec3::new(-5.0, 0.0, 0.0)), lit);
    }

    fn flat_volumes_render_finite_uniform_colour() {
        let volume = constant_volume([8, 8, 8], [1.0; 3], 3.0);
        for pipeline in Pipeline::ALL {
            let settings = RenderSettings { width: 12, height: 12, pipeline, ..RenderSettings::default() };
            let mut tf = Preset::Ramp.transfer_function();
            tf.opacity[0].alpha = 0.1;
            tf.colour[0].rgb = [0.9, 0.6, 0.3];
            let frame = render(&volume, &tf, &ortho_along_x(), &settings).unwrap();
            let centre = frame.image.pixel(6, 6);
            assert!(centre[0] > 0, "{pipeline:?}: the flat volume is visible");
            assert_eq!(frame.image.pixel(5, 6), centre, "{pipeline:?}: uniform");
        }
    }
}

both! {
    fn weak_highlights_are_dropped_below_a_quarter_level() {
        let s = shader();
        let rgb = Vec3::splat(0.5);
        let m = Material::default();
        // Sweep the angle: the result differs from full Blinn–Phong by less than 1/1024.
        for i in 0..=200 {
            let t = i as f32 / 200.0 * std::f32::consts::FRAC_PI_2;
            let g = Vec3::new(t.cos(), t.sin(), 0.0) * 3.0;
            let n_dot = t.cos().abs().min(1.0);
            let full = (rgb * (m.ambient + m.diffuse * n_dot) + Vec3::splat(m.specular * n_dot.powf(m.shininess))).min(Vec3::ONE);
            let got = s.shade(rgb, g);
            assert!((got - full).abs().max_element() < 1.0 / 1024.0 + 1e-6, "angle {t}: {got} vs {full}");
        }
    }
}

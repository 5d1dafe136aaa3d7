//! Augmentation throughput: Gaussian noise (sigma 10) + HSV hue rotation (sigma 10
//! degrees) on synthetic CTU images at the bundle size (224 x 224) and the native
//! 1280 x 1024, single-threaded and on all cores (a rayon pool of 1 vs the default
//! pool). Prints `key=value` lines and saves the source images as PNG so that
//! `benches/alb_bench.py` can time Albumentations on exactly the same pixels.
//!
//! `cargo bench -p garm-data --bench augment -- [--n224 N] [--nfull N] [--rounds R]`

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use garm_data::augment::{AugmentConfig, HueMode, augment_sample, hue, noise};
use garm_synth::{self as synth, SynthConfig};
use image::RgbImage;
use rayon::prelude::*;

fn arg(args: &[String], name: &str, default: usize) -> usize {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Best-of-`rounds` wall time of `f`, in seconds.
fn best(rounds: usize, mut f: impl FnMut()) -> f64 {
    (0..rounds)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n224 = arg(&args, "--n224", 400);
    let nfull = arg(&args, "--nfull", 24);
    let rounds = arg(&args, "--rounds", 3);
    let cores = rayon::current_num_threads();
    let cfg = AugmentConfig {
        noise_sigma: 10.0,
        hue_mode: HueMode::Hsv,
        hue_sigma: 10.0,
        flip_prob: 0.0,
        seed: 0,
    };

    // Eight distinct synthetic photos (all classes but one) as sources.
    let synth_cfg = SynthConfig {
        count: 8,
        seed: 7,
        width_px: 1280,
        height_px: 1024,
        ..SynthConfig::default()
    };
    let wardrobe = synth::wardrobe::Wardrobe::new(synth_cfg.seed, synth_cfg.garments_per_class);
    let t = Instant::now();
    let sources: Vec<RgbImage> = synth::plan(&synth_cfg)
        .par_iter()
        .map(|p| synth::render_sample(&synth_cfg, &wardrobe, p).colour)
        .collect();
    println!(
        "source_images=8 render_secs={:.3}",
        t.elapsed().as_secs_f64()
    );
    let small: Vec<RgbImage> = sources
        .iter()
        .map(|s| image::imageops::resize(s, 224, 224, image::imageops::FilterType::Triangle))
        .collect();

    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("augment-bench");
    for (name, imgs) in [("224", &small), ("1280x1024", &sources)] {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).expect("create the bench image folder");
        for (i, img) in imgs.iter().enumerate() {
            img.save(d.join(format!("img{i}.png")))
                .expect("save a bench image");
        }
    }
    println!("images_dir={}", dir.display());
    println!("cores={cores} rounds={rounds}");

    let ctu = garm_taxonomy::Taxonomy::ctu();
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool of 1");
    for (name, imgs, n) in [("224", &small, n224), ("1280x1024", &sources, nfull)] {
        let ids: Vec<String> = (0..n).map(|i| format!("cloA{:05}", i + 1)).collect();
        let work = |i: usize| {
            let img = &imgs[i % imgs.len()];
            black_box(augment_sample(img, &[], &ctu, &cfg, &ids[i], 0));
        };
        let t1 = best(rounds, || single.install(|| (0..n).for_each(work)));
        let tn = best(rounds, || (0..n).into_par_iter().for_each(work));
        // Components, single thread, on a copy (the copy is included in both).
        let sampler = noise::GaussianNoise::new(10.0);
        let tnoise = best(rounds, || {
            let mut rng = garm_data::augment::sample_rng(0, "x", 0);
            for i in 0..n {
                let mut img = imgs[i % imgs.len()].clone();
                sampler.apply(&mut img, &mut rng);
                black_box(&img);
            }
        });
        let thue = best(rounds, || {
            for i in 0..n {
                let mut img = imgs[i % imgs.len()].clone();
                hue::rotate_hue(&mut img, 7.5);
                black_box(&img);
            }
        });
        let tcopy = best(rounds, || {
            for i in 0..n {
                black_box(imgs[i % imgs.len()].clone());
            }
        });
        let mpix = (imgs[0].width() * imgs[0].height()) as f64 / 1e6;
        println!(
            "size={name} images={n} threads=1 images_per_sec={:.1} mpix_per_sec={:.1}",
            n as f64 / t1,
            n as f64 * mpix / t1
        );
        println!(
            "size={name} images={n} threads={cores} images_per_sec={:.1} mpix_per_sec={:.1}",
            n as f64 / tn,
            n as f64 * mpix / tn
        );
        println!(
            "size={name} threads=1 ms_per_image_noise={:.3} ms_per_image_hue={:.3} ms_per_image_copy={:.3}",
            tnoise * 1e3 / n as f64,
            thue * 1e3 / n as f64,
            tcopy * 1e3 / n as f64
        );
    }
}

//! The YUV 4:2:0 path of the pre-processor (`Preprocessor::run_yuv420`) on a real intersection
//! frame at 1920x1080 (`imagery/laurier-frame-27.png`, scaled, converted to limited-range
//! BT.601 4:2:0):
//! - it is the RGB of the exactly area-averaged planes (each plane averaged in f64 and rounded
//!   to the nearest level, then converted as `Yuv420Image::to_rgb` converts), value for value;
//! - against the RGB path on the same frame converted first (`run(&yuv.to_rgb())`), the order
//!   of resizing and converting changes values by a third of a level on average, by more than
//!   three levels at under 0.1 % of them (saturated edges);
//! - where a chroma plane is enlarged (small frames), its two-tap weights stay as close.

use image::RgbImage;
use image::imageops::{FilterType, resize};
use trajx_core::support::shared_data;
use trajx_detect::preprocess::{AreaKernel, Preprocessor};
use trajx_detect::source::decode_image_file;
use trajx_detect::yuv::{Yuv420Image, level, rgb_from_yuv};
use trajx_detect::{ColourOrder, InputSpec};

fn frame_1080p() -> Yuv420Image {
    let path = shared_data("imagery/laurier-frame-27.png").expect("shared data");
    let street = decode_image_file(&path).expect("decodes");
    Yuv420Image::from_rgb(&resize(&street, 1920, 1080, FilterType::Triangle))
}

/// The area average of `plane` (`w` x `h`) over output cell `(ox, oy)` of an `out_w` x `out_h`
/// grid, in f64 from the cells' overlaps.
fn exact_average(
    plane: &[u8],
    [w, h]: [usize; 2],
    [out_w, out_h]: [usize; 2],
    ox: usize,
    oy: usize,
) -> f64 {
    let (sx, sy) = (w as f64 / out_w as f64, h as f64 / out_h as f64);
    let overlap = |i: usize, s: f64, k: usize| -> f64 {
        let (a, b) = (i as f64 * s, (i + 1) as f64 * s);
        (b.min(k as f64 + 1.0) - a.max(k as f64)).max(0.0)
    };
    let (x0, x1) = (
        (ox as f64 * sx).floor() as usize,
        (((ox + 1) as f64 * sx).ceil() as usize).min(w),
    );
    let (y0, y1) = (
        (oy as f64 * sy).floor() as usize,
        (((oy + 1) as f64 * sy).ceil() as usize).min(h),
    );
    let mut sum = 0.0;
    for y in y0..y1 {
        let wy = overlap(oy, sy, y);
        for x in x0..x1 {
            sum += wy * overlap(ox, sx, x) * f64::from(plane[y * w + x]);
        }
    }
    sum / (sx * sy)
}

#[test]
fn yuv_path_is_the_rgb_of_the_exactly_averaged_planes() {
    let yuv = frame_1080p();
    // FastestDet (BGR, 1/255), and RGB with ImageNet's mean and deviation.
    let imagenet = InputSpec {
        colour: ColourOrder::Rgb,
        mean: [0.485, 0.456, 0.406],
        std: [0.229, 0.224, 0.225],
        ..InputSpec::fastestdet()
    };
    for spec in [InputSpec::fastestdet(), imagenet] {
        exactly_averaged(&yuv, &spec, [352, 352]);
    }
    // 330 rows: the last band of rows the planes are resized in before converting is short
    // (bands of 8 rows), and the exact integer weights still apply (1080 / 330 = 36 / 11).
    exactly_averaged(&yuv, &InputSpec::fastestdet(), [352, 330]);
}

fn exactly_averaged(yuv: &Yuv420Image, spec: &InputSpec, size: [usize; 2]) {
    let mut pre = Preprocessor::new(spec, size);
    let mut out = vec![f32::NAN; pre.tensor_len()];
    pre.run_yuv420(yuv, &mut out);
    let (w, h) = (1920usize, 1080usize);
    let chroma = [w / 2, h / 2];
    let plane = size[0] * size[1];
    let (mut differ, mut worst) = (0usize, 0.0f32);
    for oy in 0..size[1] {
        for ox in 0..size[0] {
            let avg =
                |p: &[u8], dims| f32::from(level(exact_average(p, dims, size, ox, oy) as f32));
            let rgb = rgb_from_yuv(
                avg(yuv.y(), [w, h]),
                avg(yuv.u(), chroma),
                avg(yuv.v(), chroma),
            )
            .map(level);
            let order = match spec.colour {
                ColourOrder::Rgb => [0usize, 1, 2],
                ColourOrder::Bgr => [2, 1, 0],
            };
            for (p, c) in order.into_iter().enumerate() {
                let want = (f32::from(rgb[c]) * spec.scale - spec.mean[p]) / spec.std[p];
                let got = out[p * plane + oy * size[0] + ox];
                if got.to_bits() != want.to_bits() {
                    differ += 1;
                    worst = worst.max((got - want).abs() * spec.std[p] / spec.scale);
                }
            }
        }
    }
    println!(
        "{differ} of {} values differ from the exact planes' RGB (worst {worst} levels)",
        3 * plane
    );
    // With AVX-512 the plane filter is exact for these sizes (integer weights); the portable
    // float filter may put an average within f32 error of a rounding boundary on the other side.
    assert!(differ * 1000 <= 3 * plane, "{differ} values differ");
    assert!(worst <= 2.5, "worst {worst}");
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512vbmi")
        && std::arch::is_x86_feature_detected!("avx512vnni")
    {
        assert_eq!(differ, 0);
    }
}

#[test]
fn resizing_before_converting_stays_close_to_converting_first() {
    let yuv = frame_1080p();
    let rgb: RgbImage = yuv.to_rgb();
    for (spec, size) in [
        (InputSpec::fastestdet(), [352usize, 352]),
        (
            InputSpec {
                filter: trajx_detect::ResizeFilter::Area,
                ..InputSpec::ultralytics()
            },
            [640, 640],
        ),
    ] {
        let mut pre = Preprocessor::new(&spec, size);
        let mut a = vec![0.0; pre.tensor_len()];
        let mut b = vec![0.0; pre.tensor_len()];
        let ta = pre.run_yuv420(&yuv, &mut a);
        let tb = pre.run(&rgb, &mut b);
        assert_eq!(ta, tb);
        let diffs: Vec<f32> = a
            .iter()
            .zip(&b)
            .map(|(x, y)| ((x - y) / spec.scale).abs())
            .collect();
        let worst = diffs.iter().copied().fold(0.0f32, f32::max);
        let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
        let over = |t: f32| diffs.iter().filter(|&&d| d > t).count();
        println!(
            "{size:?}: of {} values {} differ, {} by more than 1 level, {} by more than 3; \
             {mean:.3} levels on average, at most {worst:.0}",
            diffs.len(),
            over(0.5),
            over(1.5),
            over(3.5),
        );
        // Rounding of the resized planes (a level of chroma is 1.6 levels of red or blue) and
        // clipping at saturated edges, which averaging after converting smooths and before
        // converting does not.
        assert!(mean < 0.5, "{size:?}: mean {mean}");
        assert!(over(3.5) * 1000 < diffs.len(), "{size:?}: {}", over(3.5));
        assert!(worst <= 16.5, "{size:?}: worst {worst}");
    }
}

#[test]
fn enlarged_chroma_uses_the_two_tap_weights() {
    let rgb = frame_1080p().to_rgb();
    // 800x600 (the roadside clip's size; chroma 400x300, enlarged to 352 rows) and 352x352
    // (luma at the model's size, chroma enlarged twice) into FastestDet's 352x352.
    for (w, h) in [(800u32, 600u32), (352, 352)] {
        let yuv = Yuv420Image::from_rgb(&resize(&rgb, w, h, FilterType::Triangle));
        let mut pre = Preprocessor::new(&InputSpec::fastestdet(), [352, 352]);
        let mut a = vec![f32::NAN; pre.tensor_len()];
        let mut b = vec![f32::NAN; pre.tensor_len()];
        pre.run_yuv420(&yuv, &mut a);
        pre.run(&yuv.to_rgb(), &mut b);
        let diffs: Vec<f32> = a
            .iter()
            .zip(&b)
            .map(|(x, y)| ((x - y) * 255.0).abs())
            .collect();
        let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
        let worst = diffs.iter().copied().fold(0.0f32, f32::max);
        let over3 = diffs.iter().filter(|&&d| d > 3.5).count();
        println!(
            "{w}x{h}: {mean:.3} levels from converting first on average, {over3} values by more than 3, at most {worst:.0}"
        );
        assert!(mean < 0.6, "{w}x{h}: mean {mean}");
        assert!(over3 * 100 < diffs.len(), "{w}x{h}: {over3}");
    }
}

/// The portable plane filter (CPUs without AVX-512) against the default kernel: the same
/// values but where an average lies within float error of a rounding boundary.
#[test]
fn portable_plane_filter_agrees_with_the_default() {
    let rgb = frame_1080p().to_rgb();
    for (w, h) in [(1920u32, 1080u32), (800, 600), (1003, 757)] {
        let yuv = Yuv420Image::from_rgb(&resize(&rgb, w, h, FilterType::Triangle));
        let mut pre = Preprocessor::new(&InputSpec::fastestdet(), [352, 352]);
        let mut auto = vec![f32::NAN; pre.tensor_len()];
        pre.run_yuv420(&yuv, &mut auto);
        pre.set_area_kernel(AreaKernel::Portable);
        let mut portable = vec![f32::NAN; pre.tensor_len()];
        pre.run_yuv420(&yuv, &mut portable);
        let diffs: Vec<f32> = auto
            .iter()
            .zip(&portable)
            .map(|(a, b)| ((a - b) * 255.0).abs())
            .collect();
        let differ = diffs.iter().filter(|&&d| d > 0.5).count();
        let worst = diffs.iter().copied().fold(0.0f32, f32::max);
        println!(
            "{w}x{h}: {differ} of {} values differ between the kernels, at most {worst:.0} levels",
            diffs.len()
        );
        assert!(differ * 200 < diffs.len(), "{w}x{h}: {differ}");
        assert!(worst <= 2.5, "{w}x{h}: {worst}");
    }
}

/// Frames without pixels, odd sizes and a short tensor, in YUV and RGB: no panic, and a flat
/// frame stays flat.
#[test]
fn degenerate_frames_do_not_panic() {
    for kernel in [AreaKernel::Auto, AreaKernel::Avx2, AreaKernel::Portable] {
        degenerate_frames(kernel);
    }
}

fn degenerate_frames(kernel: AreaKernel) {
    let mut pre = Preprocessor::new(&InputSpec::fastestdet(), [352, 352]);
    pre.set_area_kernel(kernel);
    let mut out = vec![0.0; pre.tensor_len()];
    let empty = Yuv420Image::new(0, 0, vec![], vec![], vec![]).expect("empty frame");
    pre.run_yuv420(&empty, &mut out);
    for (w, h) in [(1u32, 1u32), (3, 5), (1921, 1081)] {
        let (cw, ch) = (w.div_ceil(2) as usize, h.div_ceil(2) as usize);
        let yuv = Yuv420Image::new(
            w,
            h,
            vec![126; (w * h) as usize],
            vec![128; cw * ch],
            vec![128; cw * ch],
        )
        .expect("planes fit");
        pre.run_yuv420(&yuv, &mut out);
        // Luma 126 without chroma is grey 128 in every plane.
        assert!(
            out.iter().all(|&v| (v * 255.0 - 128.0).abs() < 1e-3),
            "{w}x{h}"
        );
        let mut short = vec![0.0; 10];
        pre.run_yuv420(&yuv, &mut short);
        // The RGB path on the same sizes.
        let rgb = RgbImage::from_pixel(w, h, image::Rgb([128, 128, 128]));
        out.fill(0.0);
        pre.run(&rgb, &mut out);
        assert!(
            out.iter().all(|&v| (v * 255.0 - 128.0).abs() < 1e-3),
            "{w}x{h} RGB"
        );
        pre.run(&rgb, &mut short);
    }
    pre.run(&RgbImage::new(0, 0), &mut out);
}

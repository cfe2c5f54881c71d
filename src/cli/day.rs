//! A day in one command: `--from`, `--to` (clock times, or the words `sunrise` and `sunset`)
//! and `--every MINUTES` give the sun positions of a day's sequence, baked once and rendered as
//! numbered frames (`<weave>-<view>-0001.exr`, … for video tools) with a contact sheet of the
//! day (`<weave>-<view>-day.png`).

use anyhow::Context;
use clap::Args;
use std::path::Path;
use weavelight::light::sun::{self, LocalTime, SunParams};
use weavelight::render::image::{LinearImage, write_png_preview};

/// The most frames of one day: one a minute.
const MAX_FRAMES: usize = 24 * 60;

/// A day's sequence of times.
#[derive(Args, Debug, Clone)]
pub struct DayArgs {
    /// First time of a day's sequence: HH:MM[:SS] or `sunrise` [default: sunrise]; needs
    /// --every.
    #[arg(long, value_name = "HH:MM|sunrise", requires = "every")]
    pub from: Option<DayTime>,
    /// Last time of the sequence (included when the steps land on it): HH:MM[:SS] or `sunset`
    /// [default: sunset]; needs --every.
    #[arg(long, value_name = "HH:MM|sunset", requires = "every")]
    pub to: Option<DayTime>,
    /// Minutes between the frames of a day's sequence (1 to 1440): one bake serves every
    /// frame; frames are numbered and a contact sheet of the day is written.
    #[arg(long, value_name = "MINUTES", value_parser = clap::value_parser!(u32).range(1..=1440), conflicts_with_all = ["time", "times"])]
    pub every: Option<u32>,
}

/// A time of day, or the day's sunrise or sunset (the first or last minute the sun lights).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DayTime {
    /// A wall-clock time.
    Clock(LocalTime),
    /// The first minute of the day with the sun above the horizon.
    Sunrise,
    /// The last such minute.
    Sunset,
}

impl std::str::FromStr for DayTime {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "sunrise" => Ok(Self::Sunrise),
            "sunset" => Ok(Self::Sunset),
            clock => clock
                .parse()
                .map(Self::Clock)
                .map_err(|e| format!("{e} (or `sunrise` / `sunset`)")),
        }
    }
}

impl DayArgs {
    /// Whether a day's sequence was asked for.
    pub fn is_set(&self) -> bool {
        self.every.is_some()
    }

    /// The times of the sequence, `params_at` giving the sun's parameters at a local time of
    /// the day (for sunrise and sunset); `None` when no sequence was asked for.
    pub fn times(
        &self,
        params_at: impl Fn(LocalTime) -> SunParams,
    ) -> anyhow::Result<Option<Vec<LocalTime>>> {
        let Some(every) = self.every else {
            return Ok(None);
        };
        let needs_sun = |t: Option<DayTime>| !matches!(t, Some(DayTime::Clock(_)));
        let span = if needs_sun(self.from) || needs_sun(self.to) {
            let noon = params_at(LocalTime::new(12, 0, 0.0).expect("noon"));
            Some(sun::daylight(&params_at).with_context(|| {
                format!(
                    "the sun does not rise on {} at {}°, {}° (polar night): give --from and --to",
                    noon.date, noon.latitude_deg, noon.longitude_deg
                )
            })?)
        } else {
            None
        };
        let resolve = |t: Option<DayTime>, default: DayTime| match t.unwrap_or(default) {
            DayTime::Clock(t) => t,
            DayTime::Sunrise => span.expect("computed").0,
            DayTime::Sunset => span.expect("computed").1,
        };
        let seconds = |t: LocalTime| f64::from(t.hour * 3600 + t.minute * 60) + t.second;
        let (from, to) = (
            seconds(resolve(self.from, DayTime::Sunrise)),
            seconds(resolve(self.to, DayTime::Sunset)),
        );
        anyhow::ensure!(
            from <= to,
            "--from is after --to: a day's sequence runs forwards within one day"
        );
        let step = f64::from(every) * 60.0;
        let count = ((to - from) / step).floor() as usize + 1;
        anyhow::ensure!(count <= MAX_FRAMES, "{count} frames: at most {MAX_FRAMES}");
        let times = (0..count)
            .map(|k| {
                let s = from + k as f64 * step;
                let (hour, rest) = ((s / 3600.0).floor(), s % 3600.0);
                LocalTime::new(hour as u32, (rest / 60.0).floor() as u32, rest % 60.0)
                    .map_err(anyhow::Error::msg)
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(Some(times))
    }
}

/// The stem of frame `index` (from 0) of a day's sequence seen from `view`: numbered from 1 in
/// four digits, so `ffmpeg -i <weave>-<view>-%04d.png` reads them in order.
pub fn frame_stem(weave_name: &str, view: &str, index: usize) -> String {
    format!("{weave_name}-{view}-{:04}", index + 1)
}

/// Width of one frame on the contact sheet, pixels.
const THUMB_WIDTH: usize = 192;
/// Frames per row of the contact sheet.
const SHEET_COLUMNS: usize = 6;

/// `frame` box-filtered to at most [`THUMB_WIDTH`] pixels across: its place on the contact
/// sheet (kept instead of the frame, so a day of large frames is not held in memory).
pub fn thumbnail(frame: &LinearImage) -> anyhow::Result<LinearImage> {
    let factor = frame.width().div_ceil(THUMB_WIDTH).max(1);
    let (tw, th) = (frame.width() / factor, (frame.height() / factor).max(1));
    let rgb = frame.rgb();
    let mut thumb = vec![[0.0f32; 3]; tw * th];
    for (i, out) in thumb.iter_mut().enumerate() {
        let (x, y) = (i % tw, i / tw);
        let mut sum = [0.0f32; 3];
        for dy in 0..factor.min(frame.height()) {
            for dx in 0..factor {
                let p = rgb[(y * factor + dy) * frame.width() + x * factor + dx];
                (0..3).for_each(|c| sum[c] += p[c]);
            }
        }
        let n = (factor * factor.min(frame.height())) as f32;
        *out = sum.map(|v| v / n);
    }
    Ok(LinearImage::from_rgb(tw, th, thumb)?)
}

/// Writes the contact sheet of a day's thumbnails (in time order, all of one size) to `path`,
/// [`SHEET_COLUMNS`] a row, all at one exposure (`exposure_stops`: the brightest frame's), so
/// the day's light is seen to rise and fall.
pub fn write_contact_sheet(
    path: &Path,
    thumbs: &[LinearImage],
    exposure_stops: f32,
) -> anyhow::Result<()> {
    let first = thumbs.first().context("no frame")?;
    let (tw, th) = (first.width(), first.height());
    let columns = SHEET_COLUMNS.min(thumbs.len());
    let rows = thumbs.len().div_ceil(columns);
    let width = columns * tw;
    let mut sheet = vec![[0.0f32; 3]; width * rows * th];
    for (k, thumb) in thumbs.iter().enumerate() {
        let (ox, oy) = ((k % columns) * tw, (k / columns) * th);
        for (i, p) in thumb.rgb().iter().enumerate() {
            sheet[(oy + i / tw) * width + ox + i % tw] = *p;
        }
    }
    let image = LinearImage::from_rgb(width, rows * th, sheet)?;
    write_png_preview(path, &image, exposure_stops)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moscow(time: LocalTime) -> SunParams {
        SunParams {
            time,
            ..SunParams::default()
        }
    }

    #[test]
    fn a_day_runs_from_sunrise_to_sunset_in_steps() {
        let day = DayArgs {
            from: None,
            to: None,
            every: Some(60),
        };
        let times = day.times(moscow).unwrap().unwrap();
        let (rise, set) = sun::daylight(moscow).unwrap();
        assert_eq!(times[0], rise);
        assert!(times.windows(2).all(|w| {
            let m = |t: &LocalTime| t.hour * 60 + t.minute;
            m(&w[1]) - m(&w[0]) == 60
        }));
        let last = times.last().unwrap();
        assert!(last.hour * 60 + last.minute <= set.hour * 60 + set.minute);
        // Moscow at midsummer: up before 04:00, down after 21:00 local (UTC+3).
        assert!(rise.hour < 4 && set.hour >= 21, "{rise} – {set}");
        let clock = DayArgs {
            from: Some("10:00".parse().unwrap()),
            to: Some("11:00".parse().unwrap()),
            every: Some(20),
        };
        let times = clock.times(moscow).unwrap().unwrap();
        let labels: Vec<String> = times.iter().map(|t| t.to_string()).collect();
        assert_eq!(labels, ["10:00:00", "10:20:00", "10:40:00", "11:00:00"]);
        let backwards = DayArgs {
            from: Some("12:00".parse().unwrap()),
            to: Some("sunrise".parse().unwrap()),
            every: Some(5),
        };
        assert!(backwards.times(moscow).is_err());
    }

    #[test]
    fn polar_night_has_no_sunrise() {
        let svalbard = |time: LocalTime| SunParams {
            time,
            date: "2026-12-21".parse().unwrap(),
            latitude_deg: 78.2,
            longitude_deg: 15.6,
            utc_offset_h: 1.0,
            ..SunParams::default()
        };
        assert_eq!(sun::daylight(svalbard), None);
        let day = DayArgs {
            from: None,
            to: None,
            every: Some(30),
        };
        let err = day.times(svalbard).unwrap_err().to_string();
        assert!(err.contains("polar night"), "{err}");
    }
}

#[cfg(test)]
mod sheet_tests {
    use super::*;

    /// A thumbnail's pixel is the mean of the frame's pixels it covers.
    #[test]
    fn a_thumbnail_pixel_is_the_mean_of_its_block() {
        let width = 2 * THUMB_WIDTH;
        let rgb: Vec<[f32; 3]> = (0..width * 4).map(|i| [i as f32, 1.0, 0.0]).collect();
        let frame = LinearImage::from_rgb(width, 4, rgb).unwrap();
        let thumb = thumbnail(&frame).unwrap();
        assert_eq!((thumb.width(), thumb.height()), (THUMB_WIDTH, 2));
        let mean = (0.0 + 1.0 + width as f32 + width as f32 + 1.0) / 4.0;
        assert_eq!(thumb.rgb()[0], [mean, 1.0, 0.0]);
    }
}

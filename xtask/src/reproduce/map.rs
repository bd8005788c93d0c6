//! Map figures: a square world divided into cells, each coloured by a
//! category (F3.3's cluster map), with outlined rectangles (obstacles).

use std::path::Path;

use plotters::prelude::*;

use super::figure::PALETTE;
use super::write_file;
use crate::Error;

/// A category map of a square world.
#[derive(Debug, Clone, PartialEq)]
pub struct CategoryMap {
    /// Caption.
    pub title: String,
    /// Side of the world.
    pub size: f64,
    /// Cells per side.
    pub cells: usize,
    /// Category of each cell, row-major from the bottom left; -1: none.
    pub grid: Vec<i32>,
    /// Legend label of each category.
    pub labels: Vec<String>,
    /// Rectangles to outline, as (x0, y0, x1, y1).
    pub outlines: Vec<(f64, f64, f64, f64)>,
}

/// Draws `map` into `path` as SVG (written atomically).
pub fn write_map_svg(path: &Path, map: &CategoryMap, side: u32) -> Result<(), Error> {
    let name = path.display().to_string();
    let svg = render(map, side).map_err(|message| Error::Plot { name, message })?;
    write_file(path, svg.as_bytes())
}

fn render(map: &CategoryMap, side: u32) -> Result<String, String> {
    if map.grid.len() != map.cells * map.cells || map.cells == 0 {
        return Err(format!(
            "grid of {} places is not {}^2",
            map.grid.len(),
            map.cells
        ));
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (side + 220, side)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (left, right) = root.split_horizontally(side);
        let err = |e: DrawingAreaErrorKind<_>| e.to_string();
        let mut chart = ChartBuilder::on(&left)
            .caption(&map.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..map.size, 0.0..map.size)
            .map_err(err)?;
        chart.configure_mesh().disable_mesh().draw().map_err(err)?;
        let w = map.size / map.cells as f64;
        let cells = map
            .grid
            .iter()
            .enumerate()
            .filter(|(_, c)| **c >= 0)
            .map(|(i, &c)| {
                let (row, col) = (i / map.cells, i % map.cells);
                let (x, y) = (col as f64 * w, row as f64 * w);
                Rectangle::new(
                    [(x, y), (x + w, y + w)],
                    PALETTE[c as usize % PALETTE.len()].filled(),
                )
            });
        chart.draw_series(cells).map_err(err)?;
        chart
            .draw_series(map.outlines.iter().map(|&(x0, y0, x1, y1)| {
                Rectangle::new([(x0, y0), (x1, y1)], BLACK.stroke_width(2))
            }))
            .map_err(err)?;
        for (i, label) in map.labels.iter().enumerate() {
            let y = 40 + 26 * i as i32;
            right
                .draw(&Rectangle::new(
                    [(10, y), (28, y + 18)],
                    PALETTE[i % PALETTE.len()].filled(),
                ))
                .map_err(err)?;
            right
                .draw(&Text::new(label.clone(), (36, y + 2), ("sans-serif", 15)))
                .map_err(err)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_cells_and_rejects_bad_grids() {
        let map = CategoryMap {
            title: "t".into(),
            size: 2.0,
            cells: 2,
            grid: vec![0, 1, -1, 0],
            labels: vec!["a".into(), "b".into()],
            outlines: vec![(0.0, 0.0, 1.0, 1.0)],
        };
        let svg = render(&map, 300).unwrap();
        assert!(svg.contains("<svg"));
        assert!(svg.matches("<rect").count() >= 3);
        let bad = CategoryMap {
            grid: vec![0; 3],
            ..map
        };
        assert!(render(&bad, 300).is_err());
    }
}

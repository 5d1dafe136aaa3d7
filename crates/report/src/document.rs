//! A tiny document model (headings, paragraphs, lists, tables, images) rendered both as
//! Markdown (`index.md`, images linked) and as one self-contained HTML page (`index.html`,
//! PNG images embedded as base64 `data:` URIs).

use std::collections::BTreeMap;

use base64::Engine;

use crate::table::{TextTable, escape_html, inline_html};

/// One block of a document. Text may hold `code` spans in backticks.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A heading of level 1 to 3.
    Heading(u8, String),
    /// A paragraph.
    Para(String),
    /// A bulleted list.
    List(Vec<String>),
    /// A table.
    Table(TextTable),
    /// A PNG of the report, by file name, with its caption; `svg` when a `.svg` twin exists.
    Image {
        /// File name, e.g. `loss.png`.
        file: &'static str,
        /// Caption and alternative text.
        caption: String,
        /// Whether `file` with the extension `.svg` exists too.
        svg: bool,
    },
}

/// Markdown text of `blocks`.
pub fn to_markdown(blocks: &[Block]) -> String {
    let mut out = String::new();
    for b in blocks {
        match b {
            Block::Heading(level, text) => {
                out.push_str(&format!("{} {text}\n\n", "#".repeat(usize::from(*level))));
            }
            Block::Para(text) => out.push_str(&format!("{text}\n\n")),
            Block::List(items) => {
                for item in items {
                    out.push_str(&format!("- {item}\n"));
                }
                out.push('\n');
            }
            Block::Table(t) => {
                out.push_str(&t.to_markdown());
                out.push('\n');
            }
            Block::Image { file, caption, svg } => {
                out.push_str(&format!("![{caption}]({file})\n\n*{caption}*"));
                if *svg {
                    out.push_str(&format!(" ([SVG]({}))", svg_name(file)));
                }
                out.push_str("\n\n");
            }
        }
    }
    out
}

fn svg_name(png: &str) -> String {
    format!("{}.svg", png.trim_end_matches(".png"))
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;\
line-height:1.4}table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #bbb;\
padding:.2em .5em}td.r,th.r{text-align:right}td.l,th.l{text-align:left}thead{background:#eee}\
figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}figcaption{font-style:italic}\
code{background:#f3f3f3;padding:0 .2em}";

/// A self-contained HTML page of `blocks`; `pngs` holds the bytes of every image's file.
pub fn to_html(title: &str, blocks: &[Block], pngs: &BTreeMap<&'static str, Vec<u8>>) -> String {
    let mut out = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        escape_html(title)
    );
    for b in blocks {
        match b {
            Block::Heading(level, text) => {
                out.push_str(&format!("<h{level}>{}</h{level}>\n", inline_html(text)));
            }
            Block::Para(text) => out.push_str(&format!("<p>{}</p>\n", inline_html(text))),
            Block::List(items) => {
                out.push_str("<ul>\n");
                for item in items {
                    out.push_str(&format!("<li>{}</li>\n", inline_html(item)));
                }
                out.push_str("</ul>\n");
            }
            Block::Table(t) => out.push_str(&t.to_html()),
            Block::Image { file, caption, .. } => {
                let data = pngs.get(file).map_or_else(String::new, |bytes| {
                    base64::engine::general_purpose::STANDARD.encode(bytes)
                });
                out.push_str(&format!(
                    "<figure>\n<img alt=\"{}\" src=\"data:image/png;base64,{data}\">\n\
                     <figcaption>{}</figcaption>\n</figure>\n",
                    escape_html(&caption.replace('`', "")),
                    inline_html(caption)
                ));
            }
        }
    }
    out.push_str("</body>\n</html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_and_html_of_each_block() {
        let blocks = vec![
            Block::Heading(2, "Runs".into()),
            Block::Para("see `run.mcap` & more".into()),
            Block::List(vec!["a".into()]),
            Block::Image {
                file: "loss.png",
                caption: "loss".into(),
                svg: true,
            },
        ];
        assert_eq!(
            to_markdown(&blocks),
            "## Runs\n\nsee `run.mcap` & more\n\n- a\n\n![loss](loss.png)\n\n*loss* ([SVG](loss.svg))\n\n"
        );
        let pngs = BTreeMap::from([("loss.png", vec![1u8, 2, 3])]);
        let html = to_html("t", &blocks, &pngs);
        assert!(html.contains("<p>see <code>run.mcap</code> &amp; more</p>"));
        // base64 of 01 02 03 is "AQID".
        assert!(html.contains("src=\"data:image/png;base64,AQID\""));
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.ends_with("</html>\n"));
    }

    #[test]
    fn html_image_caption_renders_code_and_alt_text_is_plain() {
        let blocks = vec![Block::Image {
            file: "val_grid.png",
            caption: "run `sc-s0`".into(),
            svg: false,
        }];
        let html = to_html("t", &blocks, &BTreeMap::new());
        assert!(html.contains("alt=\"run sc-s0\""), "{html}");
        assert!(
            html.contains("<figcaption>run <code>sc-s0</code></figcaption>"),
            "{html}"
        );
        assert!(!html.contains('`'));
    }
}

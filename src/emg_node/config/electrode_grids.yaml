# Electrode grids as channel tables for emg_node (electrode_grids, electrode_grid_file).
# A copy of the built-in presets (emg_node/core/electrode_grids.py): edit a table, or add
# a grid under a new name, and pass this file as electrode_grid_file; a grid named here
# replaces the preset of the same name.
#
# channels: one row per row of positions as the grid lies on the skin, one entry per
# column: the 0-based channel of the grid wired to that position (the adapter's channel 1
# is 0), -1 where the grid has no electrode. Each channel 0..n-1 appears exactly once.
#
# Source: the sorting tables of openhdemg (openhdemg.library.electrodes.sort_rawemg,
# orientation 0, OTBiolab+ recordings), NOT checked against OT Bioelettronica's datasheets:
# check them against your adapter's documentation before trusting the neighbours.
electrode_grids:
  GR08MM1305:
    pitch_mm: 8.0
    channels:
      - [ 63,  38,  37,  12,  11]
      - [ 62,  39,  36,  13,  10]
      - [ 61,  40,  35,  14,   9]
      - [ 60,  41,  34,  15,   8]
      - [ 59,  42,  33,  16,   7]
      - [ 58,  43,  32,  17,   6]
      - [ 57,  44,  31,  18,   5]
      - [ 56,  45,  30,  19,   4]
      - [ 55,  46,  29,  20,   3]
      - [ 54,  47,  28,  21,   2]
      - [ 53,  48,  27,  22,   1]
      - [ 52,  49,  26,  23,   0]
      - [ 51,  50,  25,  24,  -1]
  GR04MM1305:
    pitch_mm: 4.0
    channels:
      - [ 63,  38,  37,  12,  11]
      - [ 62,  39,  36,  13,  10]
      - [ 61,  40,  35,  14,   9]
      - [ 60,  41,  34,  15,   8]
      - [ 59,  42,  33,  16,   7]
      - [ 58,  43,  32,  17,   6]
      - [ 57,  44,  31,  18,   5]
      - [ 56,  45,  30,  19,   4]
      - [ 55,  46,  29,  20,   3]
      - [ 54,  47,  28,  21,   2]
      - [ 53,  48,  27,  22,   1]
      - [ 52,  49,  26,  23,   0]
      - [ 51,  50,  25,  24,  -1]
  GR10MM0808:
    pitch_mm: 10.0
    channels:
      - [ 56,  48,  40,  32,  24,  16,   8,   0]
      - [ 57,  49,  41,  33,  25,  17,   9,   1]
      - [ 58,  50,  42,  34,  26,  18,  10,   2]
      - [ 59,  51,  43,  35,  27,  19,  11,   3]
      - [ 60,  52,  44,  36,  28,  20,  12,   4]
      - [ 61,  53,  45,  37,  29,  21,  13,   5]
      - [ 62,  54,  46,  38,  30,  22,  14,   6]
      - [ 63,  55,  47,  39,  31,  23,  15,   7]
  HD08MM1305:
    pitch_mm: 8.0
    channels:
      - [ 11,  24,  37,  50,  63]
      - [ 10,  23,  36,  49,  62]
      - [  9,  22,  35,  48,  61]
      - [  8,  21,  34,  47,  60]
      - [  7,  20,  33,  46,  59]
      - [  6,  19,  32,  45,  58]
      - [  5,  18,  31,  44,  57]
      - [  4,  17,  30,  43,  56]
      - [  3,  16,  29,  42,  55]
      - [  2,  15,  28,  41,  54]
      - [  1,  14,  27,  40,  53]
      - [  0,  13,  26,  39,  52]
      - [ -1,  12,  25,  38,  51]
  HD04MM1305:
    pitch_mm: 4.0
    channels:
      - [ 11,  24,  37,  50,  63]
      - [ 10,  23,  36,  49,  62]
      - [  9,  22,  35,  48,  61]
      - [  8,  21,  34,  47,  60]
      - [  7,  20,  33,  46,  59]
      - [  6,  19,  32,  45,  58]
      - [  5,  18,  31,  44,  57]
      - [  4,  17,  30,  43,  56]
      - [  3,  16,  29,  42,  55]
      - [  2,  15,  28,  41,  54]
      - [  1,  14,  27,  40,  53]
      - [  0,  13,  26,  39,  52]
      - [ -1,  12,  25,  38,  51]
  HD10MM0808:
    pitch_mm: 10.0
    channels:
      - [ 56,  48,  40,  32,  24,  16,   8,   0]
      - [ 57,  49,  41,  33,  25,  17,   9,   1]
      - [ 58,  50,  42,  34,  26,  18,  10,   2]
      - [ 59,  51,  43,  35,  27,  19,  11,   3]
      - [ 60,  52,  44,  36,  28,  20,  12,   4]
      - [ 61,  53,  45,  37,  29,  21,  13,   5]
      - [ 62,  54,  46,  38,  30,  22,  14,   6]
      - [ 63,  55,  47,  39,  31,  23,  15,   7]
  HD10MM0804:
    pitch_mm: 10.0
    channels:
      - [ 31,  23,  15,   7]
      - [ 30,  22,  14,   6]
      - [ 29,  21,  13,   5]
      - [ 28,  20,  12,   4]
      - [ 27,  19,  11,   3]
      - [ 26,  18,  10,   2]
      - [ 25,  17,   9,   1]
      - [ 24,  16,   8,   0]
  HD05MM0804:
    pitch_mm: 5.0
    channels:
      - [ 31,  23,  15,   7]
      - [ 30,  22,  14,   6]
      - [ 29,  21,  13,   5]
      - [ 28,  20,  12,   4]
      - [ 27,  19,  11,   3]
      - [ 26,  18,  10,   2]
      - [ 25,  17,   9,   1]
      - [ 24,  16,   8,   0]
# The public labelled facade datasets `facade3d fetch-data` puts under data_root (docs/data.md).
# Each archive is checked file by file against its manifest (sha256sum format, made from the
# copies the project was developed on); files an archive has beyond the manifest are kept and
# counted. RueMonge 2014 is handed out by ETH Zurich on request: place it by hand.
cmp:
  folder: cmp_facade_base
  url: https://cmp.felk.cvut.cz/~tylecr1/facade/CMP_facade_DB_base.zip
  manifest: cmp_facade_base.sha256
  licence: research use with attribution (Tylecek & Sara, GCPR 2013)
labelmefacade:
  folder: labelmefacade
  url: https://github.com/cvjena/labelmefacade/archive/a0dbc272351f9d6914805fbba62d75740308f52f.zip
  manifest: labelmefacade.sha256
  licence: LabelMe subset, non-commercial research (Froehlich, Rodner & Denzler, ICPR 2010)

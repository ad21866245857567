<?xml version="1.0" encoding="UTF-8"?>
<!-- The AppStream description of scanfit-gtk (checked by tests/integration/gui_desktop.sh). -->
<component type="desktop-application">
  <id>org.example.ScanFit</id>
  <metadata_license>CC0-1.0</metadata_license>
  <project_license>LicenseRef-proprietary</project_license>
  <name>ScanFit</name>
  <summary>Fit a 3D head model to a 360° face scan</summary>
  <developer_name>The scanstation developers</developer_name>
  <description>
    <p>
      ScanFit turns the 360° texture of a rotating-arm face scanner into a
      fitted, textured 3D head model. Mark feature points on the texture and
      the matching vertices on the model, and watch the texture mapping follow
      every point: the mapping is the feedback that shows whether the model
      fits.
    </p>
    <ul>
      <li>Segmented lines on the texture: left click adds a point, right click ends the line, points can be dragged</li>
      <li>Pick vertices in the 3D view, pairwise or all on one side then the other</li>
      <li>Fit in stages: placement, shape, free-form deformation, mouth and eye templates</li>
      <li>Per-organ residuals in texture pixels, undo and redo of every action</li>
    </ul>
  </description>
  <launchable type="desktop-id">org.example.ScanFit.desktop</launchable>
  <provides>
    <binary>scanfit-gtk</binary>
    <!-- the station on USB (common/version.h; board/udev/70-scanstation.rules) -->
    <modalias>usb:v1209p5C4Ed*</modalias>
  </provides>
  <categories>
    <category>Graphics</category>
    <category>3DGraphics</category>
  </categories>
  <content_rating type="oars-1.1"/>
  <releases>
    <release version="0.1.0" date="2026-12-22"/>
  </releases>
</component>

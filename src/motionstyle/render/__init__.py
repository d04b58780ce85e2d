"""Pictures of motion: side-by-side previews (MP4/GIF, or a PNG still), statistics plots, a
browser viewer; previews and viewer can colour the styled clip by what changed (``highlight``).

Examples
--------
One still of the side-by-side preview, saved as a PNG (a video is these frames in a row):

>>> import motionstyle as ms, tempfile, pathlib
>>> from motionstyle.render.preview import render_frames
>>> from motionstyle.render.scene import prepare_scenes
>>> neutral, proud = ms.demo_clips()
>>> draw = render_frames(prepare_scenes([neutral, proud]), ["neutral", "proud"], size=128)
>>> still = draw(0)
>>> still.size  # one 128-pixel panel per clip
(256, 128)
>>> still.save(pathlib.Path(tempfile.mkdtemp()) / "first_frame.png")
"""
